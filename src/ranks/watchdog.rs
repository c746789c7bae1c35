//! A watch on the calls that wait for other ranks. MPI's collectives and
//! receives block until every rank takes part; a rank that died without
//! taking the job down, or hangs (a lost node, a stuck driver), would leave
//! the others waiting forever. Each such call runs under `guard`; a thread
//! checks the call in progress, and one that has waited past the timeout
//! (`parallel.collective_timeout`) ends this process with a message naming
//! the rank, the call and the wait, which makes the launcher end the rest.
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the watching thread sees.
struct Watched {
    /// The call waiting now and since when.
    pending: Option<(&'static str, Instant)>,
    timeout: Duration,
}

pub struct Watchdog {
    watched: Arc<Mutex<Watched>>,
}

/// The default wait before a rank is taken for lost: longer than a rank
/// writing a large snapshot or checkpoint while the others wait.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(900);

/// How often the thread looks: a lock each time, nothing else.
const TICK: Duration = Duration::from_millis(50);

impl Watchdog {
    /// Watches this process's calls; `expired` gets the message (and is
    /// expected not to return: the process exits).
    pub fn start(rank: usize, ranks: usize, expired: impl Fn(String) + Send + 'static) -> Self {
        let watched = Arc::new(Mutex::new(Watched { pending: None, timeout: DEFAULT_TIMEOUT }));
        let seen = Arc::clone(&watched);
        std::thread::Builder::new()
            .name("rank watchdog".into())
            .spawn(move || loop {
                let late = {
                    let w = seen.lock().unwrap_or_else(|p| p.into_inner());
                    let late = w.pending.filter(|(_, since)| since.elapsed() > w.timeout);
                    late.map(|(what, since)| (what, since.elapsed(), w.timeout))
                };
                if let Some((what, waited, timeout)) = late {
                    expired(format!(
                        "error on rank {rank} of {ranks}: `{what}` has waited {:.0} s for the other ranks, past \
                         parallel.collective_timeout = {:.0} s: a rank is lost or stuck; ending this one (raise the \
                         timeout if a rank legitimately works that long alone)",
                        waited.as_secs_f64(),
                        timeout.as_secs_f64()
                    ));
                    return;
                }
                std::thread::sleep(TICK);
            })
            .expect("a thread for the rank watchdog");
        Self { watched }
    }

    pub fn set_timeout(&self, timeout: Duration) {
        self.lock().timeout = timeout;
    }

    /// Runs `f`, a call that waits for other ranks, under the watch.
    pub fn guard<T>(&self, what: &'static str, f: impl FnOnce() -> T) -> T {
        self.lock().pending = Some((what, Instant::now()));
        let out = f();
        self.lock().pending = None;
        out
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Watched> {
        self.watched.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn watched() -> (Watchdog, Arc<Mutex<Vec<String>>>) {
        let said = Arc::new(Mutex::new(Vec::new()));
        let log = Arc::clone(&said);
        let dog = Watchdog::start(1, 4, move |m| log.lock().unwrap().push(m));
        dog.set_timeout(Duration::from_millis(100));
        (dog, said)
    }

    #[test]
    fn a_call_that_waits_too_long_is_named() {
        let (dog, said) = watched();
        dog.guard("all_gather", || std::thread::sleep(Duration::from_millis(600)));
        let said = said.lock().unwrap();
        assert_eq!(said.len(), 1, "{said:?}");
        assert!(said[0].starts_with("error on rank 1 of 4: `all_gather` has waited"), "{}", said[0]);
    }

    #[test]
    fn calls_within_the_timeout_pass() {
        let (dog, said) = watched();
        for _ in 0..20 {
            dog.guard("swap", || std::thread::sleep(Duration::from_millis(20)));
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(said.lock().unwrap().is_empty());
    }
}
