//! This process's resident host memory, as Linux reports it: what a run
//! records in its summary so that growth over a long run shows (a leak
//! kills a day-long run long before its end). `None` where there is no
//! `/proc`. Also what is available, for refusing a case up front.

/// Host memory available to allocate now (`MemAvailable`).
pub fn available() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line["MemAvailable:".len()..].trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kib * 1024)
}

/// Resident and peak resident bytes now (`VmRSS`, `VmHWM`).
pub fn resident() -> Option<(u64, u64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = status.lines().find(|l| l.starts_with(name))?;
        let kib: u64 = line[name.len()..].trim().trim_end_matches("kB").trim().parse().ok()?;
        Some(kib * 1024)
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

#[cfg(test)]
mod tests {
    #[test]
    fn peak_covers_what_was_touched() {
        let Some((now, peak)) = super::resident() else { return };
        assert!(now > 0 && peak >= now, "{now} {peak}");
        let block = std::hint::black_box(vec![1u8; 64 << 20]);
        let (now, peak) = super::resident().unwrap();
        assert!(now >= 64 << 20 && peak >= now, "resident {now}, peak {peak} with 64 MiB touched");
        drop(block);
    }
}
