//! What a run writes while it goes: probe rows, VTK snapshots and rendered
//! frames, each at its own cadence. On several ranks every rank writes its
//! snapshot piece; rank 0 writes the rest.
use std::path::Path;

use anyhow::{Context as _, Result};

use crate::case::{Case, RenderOutput};
use crate::gpu::Gpu;
use crate::io::{write_pvtu, write_vtu, ProbeCsv, Series};
use crate::particles::{HostParticles, ParticleSet};
use crate::ranks::Comm;
use crate::render::{Camera, Frame, Renderer};
use crate::sph::SphState;

/// What a run writes into its folder.
const RUN_FILES: [&str; 9] =
    ["summary.json", "probes.csv", "validation.json", "vtk", "frames", "plots", "inundation", "ppe", "checkpoints"];

/// Makes `out` this run's: refused when it holds another run's outputs
/// (they would mix with this one's), unless `overwrite` clears them.
pub(super) fn claim(out: &Path, overwrite: bool) -> Result<()> {
    let present: Vec<&str> = RUN_FILES.into_iter().filter(|f| out.join(f).exists()).collect();
    if present.is_empty() {
        return Ok(());
    }
    anyhow::ensure!(
        overwrite,
        "the output folder {} holds another run ({}): pass --overwrite to replace it, or choose another --out",
        out.display(),
        present.join(", ")
    );
    for f in present {
        let path = out.join(f);
        let removed = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        removed.with_context(|| format!("removing the old run's {}", path.display()))?;
    }
    Ok(())
}

/// Where the outputs stood at a checkpoint.
#[derive(serde::Serialize, serde::Deserialize)]
pub(super) struct OutputsResume {
    snapshots_next: Option<f64>,
    frames_next: Option<f64>,
    series: Vec<(f64, String)>,
    /// probes.csv's length then (rank 0).
    probes_bytes: Option<u64>,
}

/// Output times every `every` seconds from t = 0.
pub(super) struct Cadence {
    next: f64,
    every: f64,
}

impl Cadence {
    pub fn every(every: Option<f64>) -> Option<Self> {
        every.map(|every| Self { next: 0.0, every })
    }

    pub fn next(&self) -> f64 {
        self.next
    }

    /// Whether time t (within eps) has reached the next output.
    pub fn due(&self, t: f64, eps: f64) -> bool {
        t >= self.next - eps
    }

    /// Moves past t (within eps): the output at t is written.
    pub fn advance(&mut self, t: f64, eps: f64) {
        while self.next <= t + eps {
            self.next += self.every;
        }
    }
}

/// The run's output files and when each is next due.
pub(super) struct Outputs<'a> {
    gpu: &'a Gpu,
    comm: &'a dyn Comm,
    case: &'a Case,
    out: &'a Path,
    /// probes.csv (rank 0).
    pub csv: Option<ProbeCsv>,
    series: Series,
    pub snapshots: Option<Cadence>,
    /// The frames' renderer (rank 0) and cadence.
    renderer: Option<Renderer>,
    pub frames: Option<Cadence>,
}

impl<'a> Outputs<'a> {
    /// Creates `out/vtk`, `out/frames` and probes.csv with the probes' names
    /// (a resumed run: opens probes.csv where the checkpoint left it).
    pub fn create(
        gpu: &'a Gpu,
        comm: &'a dyn Comm,
        case: &'a Case,
        out: &'a Path,
        probes: &[String],
        particles: u32,
        resume: Option<&OutputsResume>,
    ) -> Result<Self> {
        let root = comm.rank() == 0;
        let path = out.join("probes.csv");
        let csv = match resume.map(|r| r.probes_bytes) {
            _ if !root => None,
            Some(Some(bytes)) => Some(ProbeCsv::resume(&path, bytes)?),
            Some(None) => anyhow::bail!("rank 0's checkpoint does not say how long probes.csv was"),
            None => Some(ProbeCsv::create(&path, probes)?),
        };
        let renderer = match &case.output.render {
            Some(spec) if root => {
                crate::render::check_size(gpu, spec.width, spec.height)
                    .context("`output.render.width` and `height`")?;
                let frames = out.join("frames");
                std::fs::create_dir_all(&frames).with_context(|| format!("cannot create {}", frames.display()))?;
                Some(Renderer::new(gpu, case.dimension(), particles)?)
            }
            _ => None,
        };
        Ok(Self {
            gpu,
            comm,
            case,
            out,
            csv,
            series: Series::new(out.join("vtk").join("series.pvd")),
            snapshots: Cadence::every(case.output.vtk_interval),
            renderer,
            frames: Cadence::every(case.output.render.as_ref().map(|r| r.interval)),
        })
    }

    pub fn save(&self) -> OutputsResume {
        OutputsResume {
            snapshots_next: self.snapshots.as_ref().map(|c| c.next),
            frames_next: self.frames.as_ref().map(|c| c.next),
            series: self.series.entries().to_vec(),
            probes_bytes: self.csv.as_ref().map(|c| c.bytes()),
        }
    }

    /// The cadences and series as a checkpoint left them, the checkpoint's
    /// `frames` frames kept; snapshots and frames written after it are
    /// removed (rank 0), so the series goes on without duplicates or gaps.
    pub fn resume(&mut self, r: OutputsResume, frames: usize) -> Result<()> {
        for (c, next) in [(&mut self.snapshots, r.snapshots_next), (&mut self.frames, r.frames_next)] {
            if let (Some(c), Some(next)) = (c.as_mut(), next) {
                c.next = next;
            }
        }
        let snapshots = r.series.len();
        let root = self.comm.rank() == 0;
        self.series.resume(r.series, root)?;
        if root {
            remove_from(&self.out.join("vtk"), snapshots, &["vtu", "pvtu"])?;
            remove_from(&self.out.join("frames"), frames, &["png"])?;
        }
        Ok(())
    }

    /// Writes a snapshot at t: this rank's `.vtu` and, on several ranks, the
    /// `.pvtu` over the pieces (rank 0, once every piece is on disk).
    pub fn snapshot(&mut self, state: &SphState, t: f64) -> Result<()> {
        let (gpu, comm) = (self.gpu, self.comm);
        let stem = format!("{:05}", self.series.len());
        let vtk = self.out.join("vtk");
        let mine = state.set.download_owned(gpu)?;
        let fields = &self.case.output.fields;
        if comm.size() == 1 {
            write_vtu(&vtk.join(format!("{stem}.vtu")), &mine, fields, t)?;
            return self.series.push(t, format!("{stem}.vtu"));
        }
        write_vtu(&vtk.join(format!("{stem}_r{}.vtu", comm.rank())), &mine, fields, t)?;
        // Every piece is on disk before the file naming them.
        comm.all_min(0.0);
        if comm.rank() == 0 {
            let pieces: Vec<String> = (0..comm.size()).map(|r| format!("{stem}_r{r}.vtu")).collect();
            write_pvtu(&vtk.join(format!("{stem}.pvtu")), &pieces, fields)?;
            self.series.push(t, format!("{stem}.pvtu"))
        } else {
            self.series.push_entry(t, format!("{stem}.pvtu"));
            Ok(())
        }
    }

    /// Renders frame `k` at t: rank 0 draws every rank's particles (gathered
    /// on several ranks).
    pub fn frame(&self, state: &SphState, k: usize, t: f64) -> Result<()> {
        let (gpu, comm, case) = (self.gpu, self.comm, self.case);
        let Some(spec) = &case.output.render else { return Ok(()) };
        let gathered;
        let set = if comm.size() == 1 {
            &state.set
        } else {
            let all = comm.gather_bytes(&state.set.download_owned(gpu)?.to_bytes());
            if comm.rank() != 0 {
                return Ok(());
            }
            let mut host = HostParticles::default();
            for bytes in &all {
                host.extend_from_bytes(bytes);
            }
            gathered = ParticleSet::upload(gpu, case.dimension(), state.set.origin, &host)?;
            &gathered
        };
        let renderer = self.renderer.as_ref().expect("rank 0 has a renderer with output.render");
        let img = renderer.render(gpu, set, &frame_for(case, spec, t))?;
        img.save_png(&self.out.join("frames").join(format!("{k:05}.png")))
    }
}

/// Removes the numbered outputs (`00012.vtu`, `00012_r1.vtu`, `00012.png`)
/// of `dir` from number `first` on.
fn remove_from(dir: &Path, first: usize, extensions: &[&str]) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    for e in entries.flatten() {
        let path = e.path();
        let ext = path.extension().and_then(|x| x.to_str()).unwrap_or("");
        let stem = path.file_stem().and_then(|x| x.to_str()).unwrap_or("");
        let number = stem.split('_').next().and_then(|n| n.parse::<usize>().ok());
        if extensions.contains(&ext) && number.is_some_and(|n| n >= first) {
            std::fs::remove_file(&path)
                .with_context(|| format!("removing {} (after the checkpoint)", path.display()))?;
        }
    }
    Ok(())
}

/// The frame a case's `[output.render]` asks for at time `t`.
pub fn frame_for(case: &Case, spec: &RenderOutput, t: f64) -> Frame {
    let (lo, hi) = (&case.domain.lo, &case.domain.hi);
    let camera = match (case.dim, &spec.camera) {
        (2, _) => Camera::Fit { lo: [lo[0], lo[1]], hi: [hi[0], hi[1]] },
        (_, Some(c)) => Camera::Perspective {
            position: [c.position[0], c.position[1], c.position[2]],
            target: [c.target[0], c.target[1], c.target[2]],
            fov_deg: c.fov,
        },
        _ => {
            let c = [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]));
            let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
            Camera::Perspective {
                position: [c[0] + 0.3 * size, c[1] - 1.6 * size, c[2] + 0.9 * size],
                target: c,
                fov_deg: 40.0,
            }
        }
    };
    Frame {
        width: spec.width,
        height: spec.height,
        field: spec.field,
        colormap: spec.colormap,
        range: spec.range,
        camera,
        radius: 0.5 * case.dx,
        time: t,
    }
}
