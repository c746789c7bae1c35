//! `cargo bench`: the same table as `wgsph bench`, JSON in target/bench.json.
fn main() -> anyhow::Result<()> {
    let gpu = wgsph::gpu::Gpu::new()?;
    let opts = wgsph::bench::BenchOptions { json: Some("target/bench.json".into()), ..Default::default() };
    let report = wgsph::bench::run(&gpu, &opts)?;
    println!("{}", wgsph::bench::table(&report));
    Ok(())
}
