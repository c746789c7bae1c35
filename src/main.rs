//! The `wgsph` command line.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};
use tracing_subscriber::EnvFilter;
use wgsph::gpu::Gpu;

#[derive(Parser)]
#[command(name = "wgsph", version, about = "GPU-first SPH fluid engine on wgpu")]
struct Cli {
    /// More log output (-v info, -vv debug); WGSPH_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Neighbour-loop strategy: `cells` (walk the cell strips), `lists`
    /// (per-step neighbour lists) or `auto` (the default: lists on a CPU
    /// driver for the implicit solvers and 3D WCSPH, cells otherwise).
    #[arg(long, global = true, value_name = "STRATEGY")]
    neighbours: Option<wgsph::grid::Neighbours>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the GPU adapters, the one chosen, its features and limits.
    Info,
    /// Check a multi-rank launch (`mpirun -n R wgsph ranks`): each rank
    /// prints the GPU it took; the ranks test a reduction and neighbour swaps.
    /// With --case, also how that case splits over the ranks.
    Ranks {
        /// A case file to decompose.
        #[arg(long)]
        case: Option<PathBuf>,
        /// Override a case field (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Plan for this many ranks instead of the launch's.
        #[arg(long)]
        ranks: Option<usize>,
    },
    /// Run a case: VTK snapshots, probes.csv and summary.json in --out.
    Run {
        /// Case file (configs/*.toml).
        case: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
        /// Override a case field, e.g. --set dx=0.005 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Write step STEP's pressure system (matrix, right-hand side,
        /// solution) to OUT/ppe/ in Matrix Market format (implicit schemes).
        #[arg(long, value_name = "STEP")]
        dump_ppe: Option<u64>,
        /// Record at most N steps per GPU submission (default 254; 1 reads
        /// the clock back after every step). Schemes that pick dt on the
        /// host always take one.
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=254))]
        steps_per_submit: Option<u32>,
        /// Replace the run already in the output folder (else a used
        /// folder is refused).
        #[arg(long, conflicts_with = "restart")]
        overwrite: bool,
        /// Resume the run in --out from its newest complete checkpoint, or
        /// from FILE (any rank's file of one; see [output.checkpoint]):
        /// probes.csv and the VTK series go on from there.
        #[arg(long, value_name = "FILE", num_args = 0..=1)]
        restart: Option<Option<PathBuf>>,
    },
    /// Build a case and time a few steps of it, without running it: particle
    /// counts, bytes on the device, where the probes sit, the water left
    /// out, the time step and the estimated wall time to the end.
    Check {
        /// Case file (configs/*.toml).
        case: PathBuf,
        /// Override a case field (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Steps of the timed trial (0: build only), in four submissions.
        #[arg(long, default_value_t = 20)]
        steps: u64,
        /// Also write the report as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Build a water block in a tank, sort it into cells, compute density and
    /// print neighbour statistics.
    Demo {
        /// Demo case file.
        #[arg(default_value = "configs/demo_block_2d.toml")]
        case: PathBuf,
        /// Output folder for summary.json and particles.csv.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Override a case field, e.g. --set dx=0.0025 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Render a snapshot (.vtu) to a PNG image on the GPU.
    Render {
        /// The snapshot, e.g. out/dam_break/vtk/00010.vtu.
        snapshot: PathBuf,
        /// The image to write.
        #[arg(long, default_value = "frame.png")]
        out: PathBuf,
        #[arg(long, value_enum, default_value = "speed")]
        field: wgsph::render::RenderField,
        #[arg(long, value_enum, default_value = "viridis")]
        colormap: wgsph::render::Colormap,
        /// Fixed colour range MIN,MAX (default: the fluid's range).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        range: Option<Vec<f32>>,
        /// Image size WIDTHxHEIGHT.
        #[arg(long, default_value = "1280x720")]
        size: String,
        /// Particle radius [m] (default: half the mean spacing).
        #[arg(long)]
        radius: Option<f64>,
        /// 3D camera X,Y,Z,TARGET_X,TARGET_Y,TARGET_Z,FOV_DEGREES.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        camera: Option<Vec<f64>>,
    },
    /// Compare a finished run's probes with an experiment; writes
    /// validation.json and PNG plots into the run folder.
    Validate {
        #[arg(value_enum)]
        experiment: Experiment,
        /// The run's output folder (holding probes.csv).
        run: PathBuf,
        /// The experiment's data folder (default: <experiment> under
        /// $WGSPH_VALIDATION_DATA, else the checkout's validation/data/).
        #[arg(long)]
        data: Option<PathBuf>,
        /// The case the run was made from (bp4: the wave's H/d and depth).
        #[arg(long)]
        case: Option<PathBuf>,
        /// Overrides the run was made with, as for `wgsph run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Kernel throughput table (copy bandwidth, sort, density, steps, render)
    /// and the pressure-solver table.
    Bench {
        /// Also write the report as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Only benches whose name contains this (e.g. sort, density).
        #[arg(long)]
        filter: Option<String>,
        /// Particle counts to run.
        #[arg(long, value_delimiter = ',', default_values_t = vec![100_000u32, 1_000_000])]
        sizes: Vec<u32>,
        /// Timed repeats per bench (the median is reported).
        #[arg(long, default_value_t = 10)]
        repeats: usize,
        /// Particle counts of the solver table's 2D dam breaks (the flag alone: none).
        #[arg(long, value_delimiter = ',', num_args = 0.., default_values_t = vec![1_000usize, 4_000, 10_000, 24_000])]
        solver_sizes: Vec<usize>,
        /// Particle counts of the solver table's 3D dam breaks (the flag alone: none).
        #[arg(long, value_delimiter = ',', num_args = 0.., default_values_t = vec![20_000usize])]
        solver_sizes_3d: Vec<usize>,
        /// Rank counts of the rank table (`--filter ranks`; several need an
        /// MPI build and mpirun).
        #[arg(long, value_delimiter = ',', default_values_t = vec![1usize, 2, 4])]
        ranks: Vec<usize>,
        /// Spacings of the VMS table (`--filter vms`: the constriction tank
        /// with each preconditioner).
        #[arg(long, value_delimiter = ',', default_values_t = vec![0.01f64, 0.0075, 0.005])]
        vms_dx: Vec<f64>,
        /// Steps of each VMS table run.
        #[arg(long, default_value_t = 20)]
        vms_steps: u32,
        /// Write each solver-table system (Shao-Lo Laplacian) here as Matrix
        /// Market files, for other solvers (benches/amg/compare.sh).
        #[arg(long)]
        dump_systems: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Experiment {
    /// The Lobovský et al. (2014) dam break, H = 300 mm.
    Lobovsky,
    /// NTHMP BP4: solitary-wave runup on a 1:19.85 beach (needs --case).
    Bp4,
    /// NTHMP BP7: the Monai valley's gauges ch5, ch7, ch9 and runup.
    Bp7,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let default = ["warn", "info", "debug"][cli.verbose.min(2) as usize];
    let filter = EnvFilter::try_from_env("WGSPH_LOG")
        .unwrap_or_else(|_| EnvFilter::new(format!("{default},wgpu_core=warn,wgpu_hal=warn,naga=warn")));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
    if let Some(n) = cli.neighbours {
        n.force();
    }
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<wgsph::run::Interrupted>() {
            Some(stop) => {
                eprintln!("{stop}");
                ExitCode::from(stop.exit_code)
            }
            None => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Info => info(),
        Command::Ranks { case, sets, ranks } => wgsph::ranks::on_world(|comm| {
            let gpu = Gpu::new()?;
            let (line, verdict) = wgsph::ranks::check::check(comm, &gpu.info.name)?;
            println!("{line}");
            if let Some(v) = verdict {
                println!("{v}");
                if let Some(case) = &case {
                    let parsed = wgsph::case::load_case(case, &sets)?;
                    print!("{}", wgsph::ranks::plan::plan(&parsed, ranks.unwrap_or(comm.size()))?.report());
                }
            }
            Ok(())
        }),
        Command::Run { case, out, sets, quiet, dump_ppe, steps_per_submit, overwrite, restart } => {
            wgsph::ranks::on_world(|comm| {
                let parsed = wgsph::case::load_case(&case, &sets)?;
                let gpu = Gpu::new()?;
                let name = case.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                let restart = restart.map(|f| f.map_or(wgsph::run::Restart::Newest, wgsph::run::Restart::File));
                let opts = wgsph::run::RunOptions {
                    progress: !quiet,
                    dump_ppe,
                    steps_per_submit,
                    overwrite,
                    restart,
                    max_steps: None,
                };
                let s = wgsph::run::run_on(&gpu, comm, &parsed, &name, &out, opts)?;
                if comm.rank() != 0 {
                    return Ok(());
                }
                println!(
                "{}: {} steps to t = {:.4} s in {:.1} s ({:.3e} particle-steps/s), dt {:.2e}..{:.2e} s, {} particles ({} fluid){}",
                s.case, s.steps, s.sim_time, s.wall_time_s, s.particle_steps_per_s, s.dt_min, s.dt_max, s.particles.total, s.particles.fluid,
                if comm.size() > 1 { format!(" on {} ranks", comm.size()) } else { String::new() }
            );
                println!(
                    "wrote {}/summary.json, {}/probes.csv, {} snapshots in {}/vtk/series.pvd",
                    out.display(),
                    out.display(),
                    s.snapshots,
                    out.display()
                );
                if let Some(h) = &s.hydrostatic {
                    print!("{}", h.report());
                }
                if let Some(experiment) = wgsph::validate::Experiment::of_case(&parsed) {
                    match wgsph::validate::compare(experiment, &out, None, Some((&parsed, &case))) {
                        Ok(r) => {
                            print!("{r}");
                            println!("wrote {}/validation.json and plots in {}/plots/", out.display(), out.display());
                        }
                        Err(e) => tracing::warn!("validation skipped: {e:#}"),
                    }
                }
                Ok(())
            })
        }
        Command::Check { case, sets, steps, json } => {
            let parsed = wgsph::case::load_case(&case, &sets)?;
            let gpu = Gpu::new()?;
            let name = case.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            print!("{}", wgsph::run::check::check_to(&gpu, &parsed, &name, steps, json.as_deref())?);
            Ok(())
        }
        Command::Render { snapshot, out, field, colormap, range, size, radius, camera } => {
            render(&snapshot, &out, field, colormap, range, &size, radius, camera)
        }
        Command::Validate { experiment, run, data, case, sets } => {
            let parsed = case.as_ref().map(|c| wgsph::case::load_case(c, &sets)).transpose()?;
            let experiment = match experiment {
                Experiment::Lobovsky => wgsph::validate::Experiment::Lobovsky,
                Experiment::Bp4 => wgsph::validate::Experiment::Bp4,
                Experiment::Bp7 => wgsph::validate::Experiment::Bp7,
            };
            let report =
                wgsph::validate::compare(experiment, &run, data.as_deref(), parsed.as_ref().zip(case.as_deref()))?;
            print!("{report}");
            println!("wrote {}/validation.json and plots in {}/plots/", run.display(), run.display());
            Ok(())
        }
        Command::Demo { case, out, sets } => {
            let gpu = Gpu::new()?;
            let s = wgsph::demo::run(&gpu, &case, &sets, &out)?;
            println!("device        {} ({})", s.device.name, s.device.backend);
            println!(
                "particles     {} ({} fluid, {} wall), {} bytes on the device",
                s.particles, s.fluid, s.wall, s.bytes_on_device
            );
            println!(
                "cells         {:?} = {} ({} occupied, {:.1} mean / {} max particles each)",
                &s.grid_dims[..s.dim],
                s.cells,
                s.occupied_cells,
                s.particles_per_occupied_cell.mean,
                s.particles_per_occupied_cell.max
            );
            let nb = &s.neighbours_per_fluid_particle;
            println!("neighbours    {} min / {:.2} mean / {} max per fluid particle", nb.min, nb.mean, nb.max);
            let rho = &s.fluid_density;
            println!("density       {:.2} min / {:.2} mean / {:.2} max kg/m^3 (fluid)", rho.min, rho.mean, rho.max);
            println!(
                "interior      {} particles, max |rho/rho0 - 1| = {:.3e}",
                s.interior_particles, s.interior_density_max_rel_error
            );
            println!("out of domain {}", s.out_of_domain);
            println!("GPU time      sort {:.3} ms, density {:.3} ms ({})", s.sort_ms, s.density_ms, s.timing);
            println!("wrote         {}/summary.json, {}/particles.csv", out.display(), out.display());
            Ok(())
        }
        Command::Bench {
            json,
            filter,
            sizes,
            repeats,
            solver_sizes,
            solver_sizes_3d,
            ranks,
            vms_dx,
            vms_steps,
            dump_systems,
        } => {
            let gpu = Gpu::new()?;
            let opts = wgsph::bench::BenchOptions {
                filter,
                sizes,
                repeats,
                json,
                solver_sizes,
                solver_sizes_3d,
                ranks,
                vms_spacings: vms_dx,
                vms_steps,
                dump_systems,
            };
            let report = wgsph::bench::run(&gpu, &opts)?;
            println!("{}", wgsph::bench::table(&report));
            Ok(())
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn render(
    snapshot: &std::path::Path,
    out: &std::path::Path,
    field: wgsph::render::RenderField,
    colormap: wgsph::render::Colormap,
    range: Option<Vec<f32>>,
    size: &str,
    radius: Option<f64>,
    camera: Option<Vec<f64>>,
) -> Result<()> {
    use anyhow::Context as _;
    use wgsph::render::{Camera, Frame, Renderer};
    if let Some(r) = &range {
        anyhow::ensure!(r.len() == 2, "--range takes MIN,MAX (two comma-separated numbers), got {} values", r.len());
    }
    if let Some(c) = &camera {
        anyhow::ensure!(
            c.len() == 7,
            "--camera takes X,Y,Z,TARGET_X,TARGET_Y,TARGET_Z,FOV_DEGREES (seven comma-separated numbers), got {} values",
            c.len()
        );
    }
    let (w, h) = size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .context("--size must be WIDTHxHEIGHT, e.g. 1280x720")?;
    let snap = wgsph::io::read_vtu(snapshot)?;
    let p = &snap.particles;
    anyhow::ensure!(!p.is_empty(), "{} holds no particles", snapshot.display());
    let dim = if snap.planar { wgsph::Dim::Two } else { wgsph::Dim::Three };
    let d = dim.n();
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for q in &p.pos {
        for a in 0..3 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    let volume: f64 = (0..d).map(|a| (hi[a] - lo[a]).max(1e-9)).product();
    let radius = radius.unwrap_or(0.5 * (volume / p.len() as f64).powf(1.0 / d as f64));
    let camera = match (dim, camera) {
        (wgsph::Dim::Two, _) => Camera::Fit { lo: [lo[0], lo[1]], hi: [hi[0], hi[1]] },
        (_, Some(c)) => Camera::Perspective { position: [c[0], c[1], c[2]], target: [c[3], c[4], c[5]], fov_deg: c[6] },
        _ => {
            let c = [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]));
            let s = (hi[0] - lo[0]).max(hi[1] - lo[1]);
            Camera::Perspective { position: [c[0] + 0.3 * s, c[1] - 1.6 * s, c[2] + 0.9 * s], target: c, fov_deg: 40.0 }
        }
    };
    let gpu = Gpu::new()?;
    let set = wgsph::particles::ParticleSet::upload(&gpu, dim, lo, p)?;
    let frame = Frame {
        width: w,
        height: h,
        field,
        colormap,
        range: range.map(|r| [r[0], r[1]]),
        camera,
        radius,
        time: snap.time,
    };
    let img = Renderer::new(&gpu, dim, set.n)?.render(&gpu, &set, &frame)?;
    img.save_png(out)?;
    println!("wrote {} ({w}x{h}, {} particles, t = {:.4} s)", out.display(), set.n, snap.time);
    Ok(())
}

fn info() -> Result<()> {
    let adapters = Gpu::adapters();
    println!("adapters (preference order; WGSPH_ADAPTER=<index> picks one):");
    for (i, a) in adapters.iter().enumerate() {
        let info = a.get_info();
        println!(
            "  [{i}] {} — {:?}, {:?}, driver {} {}",
            info.name, info.backend, info.device_type, info.driver, info.driver_info
        );
    }
    let gpu = Gpu::new()?;
    let i = &gpu.info;
    println!("\nchosen: {}", i.name);
    println!("  backend      {:?}", i.backend);
    println!("  device type  {:?}", i.device_type);
    println!("  driver       {} ({})", i.driver, i.driver_info);
    println!("  vendor/device {:#06x}/{:#06x}", i.vendor, i.device);
    println!(
        "  timestamps   {}",
        if gpu.has_timestamps() { "yes (profiler uses them)" } else { "no (profiler falls back to wall clock)" }
    );
    let adapter_features = adapters.first().map(|a| a.features()).unwrap_or_default();
    println!("  adapter features:");
    for (name, _) in adapter_features.iter_names() {
        println!("    {name}");
    }
    let l = &gpu.limits;
    println!("  limits (requested as the adapter offers them):");
    println!("    max_buffer_size                      {}", l.max_buffer_size);
    println!("    max_storage_buffer_binding_size      {}", l.max_storage_buffer_binding_size);
    println!("    max_storage_buffers_per_shader_stage {}", l.max_storage_buffers_per_shader_stage);
    println!("    max_uniform_buffer_binding_size      {}", l.max_uniform_buffer_binding_size);
    println!("    max_compute_workgroups_per_dimension {}", l.max_compute_workgroups_per_dimension);
    println!("    max_compute_invocations_per_workgroup {}", l.max_compute_invocations_per_workgroup);
    println!("    max_compute_workgroup_storage_size   {}", l.max_compute_workgroup_storage_size);
    println!("    max_bind_groups                      {}", l.max_bind_groups);
    Ok(())
}
