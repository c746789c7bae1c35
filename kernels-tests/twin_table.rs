//! docs/testing.md's table of kernels and twins names every shader in
//! `shaders/` and only tests that exist.
use std::path::Path;

#[test]
fn every_shader_is_in_the_twin_table_and_every_test_named_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/testing.md")).unwrap();
    let table: Vec<(&str, &str)> =
        doc.lines().filter(|l| l.starts_with("| `")).filter_map(|l| l.trim_matches('|').split_once(" | ")).collect();
    for stem in wgsph::gpu::shaders::kernel_names() {
        let quoted = format!("`{stem}`");
        assert!(table.iter().any(|(s, _)| s.contains(&quoted)), "kernel {stem}.wgsl has no twin in docs/testing.md");
    }
    for (_, tests) in &table {
        for named in tests.split('`').skip(1).step_by(2) {
            let Some((module, test)) = named.split_once("::") else { continue };
            let source = std::fs::read_to_string(root.join("kernels-tests").join(format!("{module}.rs")))
                .unwrap_or_else(|_| panic!("docs/testing.md names {named}: no kernels-tests/{module}.rs"));
            // `module::*part*` names the module's tests whose names hold `part`.
            let stem = test.trim_matches('*');
            let found = if test.contains('*') {
                source.split("#[test]").skip(1).any(|t| t.split('(').next().is_some_and(|head| head.contains(stem)))
            } else {
                source.contains(&format!("fn {stem}("))
            };
            assert!(found, "docs/testing.md names {named}: no such test");
        }
    }
}
