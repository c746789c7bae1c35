//! The WGSL sources under `shaders/` (embedded at build time), composed into
//! modules: a generated preamble for the dimension and workgroup size, then
//! the kernel with its `#import`s of `shaders/shared/` resolved once each.
//! Kernels sit in folders that mirror `src/` and are named by file name.
use std::collections::HashSet;

use anyhow::{anyhow, bail, Result};

use crate::Dim;

include!(concat!(env!("OUT_DIR"), "/shader_files.rs"));

/// Every embedded file: (name relative to `shaders/` without `.wgsl`, source).
pub fn files() -> &'static [(&'static str, &'static str)] {
    SHADER_FILES
}

/// Kernels by file name: every file outside `shared/` (which holds the
/// imported modules), in folders that mirror `src/`; the names are unique.
pub fn kernel_names() -> impl Iterator<Item = &'static str> {
    SHADER_FILES.iter().map(|(n, _)| *n).filter(|n| !n.starts_with("shared/")).map(|n| n.rsplit('/').next().unwrap())
}

/// A kernel by its file name, or a module by `shared/name`.
fn source(name: &str) -> Result<&'static str> {
    SHADER_FILES
        .iter()
        .find(|(n, _)| *n == name || !n.starts_with("shared/") && n.rsplit('/').next() == Some(name))
        .map(|(_, s)| *s)
        .ok_or_else(|| anyhow!("no shader `{name}.wgsl` under shaders/"))
}

/// Dimension-generic types: kernels are written once against `vecd`/`ivecd`.
fn preamble(dim: Dim, workgroup: u32) -> String {
    let (n, sw, to3) = match dim {
        Dim::Two => (2, "xy", "vec3<f32>(v, 0.0)"),
        Dim::Three => (3, "xyz", "v"),
    };
    format!(
        "// generated: dimension and workgroup size\n\
         const DIM: u32 = {n}u;\n\
         const WG: u32 = {workgroup}u;\n\
         alias vecd = vec{n}<f32>;\n\
         alias ivecd = vec{n}<i32>;\n\
         alias uvecd = vec{n}<u32>;\n\
         fn vecd_of(v: vec4<f32>) -> vecd {{ return v.{sw}; }}\n\
         fn ivecd_of(v: vec4<i32>) -> ivecd {{ return v.{sw}; }}\n\
         fn uvecd_of(v: vec4<u32>) -> uvecd {{ return v.{sw}; }}\n\
         fn vec3_of(v: vecd) -> vec3<f32> {{ return {to3}; }}\n"
    )
}

fn resolve(name: &str, seen: &mut HashSet<String>, out: &mut String) -> Result<()> {
    if !seen.insert(name.to_string()) {
        return Ok(());
    }
    let src = source(name)?;
    out.push_str(&format!("// ---- {name}.wgsl\n"));
    for (line_no, line) in src.lines().enumerate() {
        if let Some(rest) = line.trim().strip_prefix("#import") {
            let module = rest.trim();
            if module.is_empty() {
                bail!("{name}.wgsl:{}: `#import` needs a module name", line_no + 1);
            }
            resolve(&format!("shared/{module}"), seen, out)?;
            out.push_str(&format!("// ---- {name}.wgsl (continued)\n"));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    Ok(())
}

/// The full WGSL text of kernel `name` for `dim` and workgroup size `workgroup`.
pub fn compose(name: &str, dim: Dim, workgroup: u32) -> Result<String> {
    let mut out = preamble(dim, workgroup);
    resolve(name, &mut HashSet::new(), &mut out)?;
    Ok(out)
}

/// Parses and validates a composed module with naga, allowing only what
/// every WebGPU device offers (no f64, subgroups or float atomics).
pub fn validate(name: &str, wgsl: &str) -> Result<()> {
    let module = naga::front::wgsl::parse_str(wgsl)
        .map_err(|e| anyhow!("{name}.wgsl does not parse:\n{}", e.emit_to_string(wgsl)))?;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
        .validate(&module)
        .map_err(|e| anyhow!("{name}.wgsl is not valid:\n{}", e.emit_to_string(wgsl)))?;
    Ok(())
}

/// Asserts that the Rust mirror `T` of the WGSL struct `name` declared in
/// `file` (a kernel or a `shared/` module) has the layout naga gives it, in
/// 2D and 3D: the same size, padded to a multiple of 16 bytes as the
/// parameter buffers are, and no stricter alignment.
#[cfg(test)]
pub(crate) fn assert_mirrors<T>(file: &str, name: &str) {
    let marker = format!("// ---- {file}\n");
    for dim in [Dim::Two, Dim::Three] {
        let src = kernel_names()
            .filter_map(|k| compose(k, dim, 64).ok())
            .find(|src| src.contains(&marker))
            .unwrap_or_else(|| panic!("no kernel includes {file}"));
        let module = naga::front::wgsl::parse_str(&src).expect("kernels parse");
        let (handle, _) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{file} declares no `struct {name}`"));
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).expect("kernels lay out");
        let (size, align) = (layouter[handle].size, layouter[handle].alignment.round_up(1));
        assert_eq!(
            std::mem::size_of::<T>(),
            size.next_multiple_of(16) as usize,
            "`{name}` ({dim:?}): Rust size vs WGSL"
        );
        assert!(std::mem::align_of::<T>() <= align as usize, "`{name}` ({dim:?}): Rust alignment vs WGSL");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A broken shader fails `cargo test`, not a user's run.
    #[test]
    fn every_kernel_validates_in_2d_and_3d() {
        let names: Vec<_> = kernel_names().collect();
        assert!(names.len() >= 8, "kernels found: {names:?}");
        for name in names {
            for dim in [Dim::Two, Dim::Three] {
                for wg in [64, 256] {
                    let src = compose(name, dim, wg).unwrap();
                    validate(name, &src).unwrap_or_else(|e| panic!("{dim:?} WG={wg}: {e}"));
                    // Parameters come from storage buffers (`Gpu::params`: the
                    // software driver leaks a recompiled kernel per dispatch
                    // for uniform buffers that steer loops).
                    assert!(!src.contains("var<uniform>"), "{name}.wgsl declares a uniform buffer");
                }
            }
        }
    }

    /// Kernels are found by file name, so no two may share one.
    #[test]
    fn kernel_names_are_unique() {
        let mut names: Vec<_> = kernel_names().collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n, "two kernel files under shaders/ share a name");
    }

    #[test]
    fn imports_resolve_once() {
        let src = compose("density", Dim::Two, 64).unwrap();
        assert_eq!(src.matches("// ---- shared/cells.wgsl\n").count(), 1);
        assert!(!src.contains("#import"));
    }

    #[test]
    fn missing_import_is_an_error() {
        let mut seen = HashSet::new();
        let err = resolve("shared/does_not_exist", &mut seen, &mut String::new()).unwrap_err();
        assert!(err.to_string().contains("does_not_exist"));
    }
}
