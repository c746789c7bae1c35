//! Adapter and device choice: a real GPU when one is present, else the
//! software Vulkan driver, always with the adapter's own limits.
use std::sync::{Arc, Mutex};

use anyhow::{anyhow, Context as _, Result};
use serde::Serialize;

/// Mesa's window-system probe prints `error: XDG_RUNTIME_DIR is invalid or
/// not set in the environment.` where no login session made that folder (a
/// batch node, CI, a container); the run is fine, but the line reads like a
/// failure. So when it is unset or missing, point it at a private folder of
/// our own (0700, this user's) before the first instance is made.
fn ensure_runtime_dir() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir()) {
            return;
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
            let Ok(uid) = std::fs::metadata("/proc/self").map(|m| m.uid()) else { return };
            let dir = std::env::temp_dir().join(format!("wgsph-runtime-{uid}"));
            let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
            let ours = std::fs::symlink_metadata(&dir)
                .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o777 == 0o700);
            if ours {
                std::env::set_var("XDG_RUNTIME_DIR", &dir);
            }
        }
    });
}

/// The device every kernel and buffer of a run lives on.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    pub features: wgpu::Features,
    /// The first GPU error no error scope caught: `wait` (and so every
    /// read-back) fails with it, so a run never goes on from, or writes,
    /// what a rejected pass left behind.
    uncaptured: Arc<Mutex<Option<String>>>,
    /// Compute dispatches recorded so far (the benches' passes per step).
    dispatches: std::sync::atomic::AtomicU64,
}

/// What `wgsph info` prints and what benches and summaries record.
#[derive(Debug, Clone, Serialize)]
pub struct DeviceReport {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
}

/// This process's rank within its node, as MPI launchers and Slurm set it.
pub fn local_rank() -> Option<usize> {
    ["OMPI_COMM_WORLD_LOCAL_RANK", "MPI_LOCALRANKID", "SLURM_LOCALID"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse().ok())
}

/// The adapter index (in preference order) local rank `local` takes: the
/// adapters as good as the best one, round robin.
pub fn rank_choice(infos: &[wgpu::AdapterInfo], local: usize) -> usize {
    let Some(best) = infos.first() else {
        return 0;
    };
    let key = |i: &wgpu::AdapterInfo| (type_rank(i.device_type), backend_rank(i.backend));
    let peers = infos.iter().take_while(|i| key(i) == key(best)).count();
    local % peers
}

/// Lower is preferred: discrete over integrated over virtual over CPU.
fn type_rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

fn backend_rank(b: wgpu::Backend) -> u32 {
    match b {
        wgpu::Backend::Vulkan => 0,
        wgpu::Backend::Metal => 1,
        wgpu::Backend::Dx12 => 2,
        _ => 3,
    }
}

impl Gpu {
    /// Opens the preferred adapter. `WGSPH_ADAPTER=<index>` picks another from
    /// `wgsph info`'s list (a debugging session). Under an MPI launcher each
    /// rank of a node takes the next of the node's best adapters by its local
    /// rank (ranks share one when there are fewer GPUs than ranks).
    pub fn new() -> Result<Self> {
        let choice = std::env::var("WGSPH_ADAPTER")
            .ok()
            .map(|s| s.parse::<usize>().context("WGSPH_ADAPTER must be an adapter index from `wgsph info`"))
            .transpose()?;
        match (choice, local_rank()) {
            (None, Some(local)) => {
                let infos: Vec<_> = Self::adapters().iter().map(|a| a.get_info()).collect();
                Self::open(Some(rank_choice(&infos, local)))
            }
            _ => Self::open(choice),
        }
    }

    /// Adapters in preference order, best first.
    pub fn adapters() -> Vec<wgpu::Adapter> {
        ensure_runtime_dir();
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let mut adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        adapters.sort_by_key(|a| {
            let i = a.get_info();
            (type_rank(i.device_type), backend_rank(i.backend))
        });
        adapters
    }

    pub fn open(choice: Option<usize>) -> Result<Self> {
        let adapters = Self::adapters();
        if adapters.is_empty() {
            return Err(anyhow!(
                "no GPU adapter found. Install a Vulkan driver for your GPU, or on a machine \
                 without one the software Vulkan driver: Debian/Ubuntu package `mesa-vulkan-drivers` \
                 (lavapipe) with `libvulkan1`"
            ));
        }
        let index = choice.unwrap_or(0);
        let adapter = adapters.get(index).ok_or_else(|| {
            anyhow!("adapter {index} does not exist: {} adapter(s) found (see `wgsph info`)", adapters.len())
        })?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        // Only what every kernel can do without: timestamps for the profiler.
        let wanted = wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS;
        let features = adapter.features() & wanted;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("wgsph"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .with_context(|| format!("could not open device `{}`", info.name))?;
        let uncaptured = Arc::new(Mutex::new(None));
        let first = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            tracing::error!("GPU error: {e}");
            first.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert_with(|| e.to_string());
        }));
        tracing::info!(adapter = %info.name, backend = ?info.backend, "GPU device opened");
        Ok(Self { device, queue, info, limits, features, uncaptured, dispatches: Default::default() })
    }

    pub fn report(&self) -> DeviceReport {
        DeviceReport {
            name: self.info.name.clone(),
            backend: format!("{:?}", self.info.backend),
            device_type: format!("{:?}", self.info.device_type),
            driver: self.info.driver.clone(),
            driver_info: self.info.driver_info.clone(),
        }
    }

    /// Compute dispatches recorded since the device was opened.
    pub fn dispatches(&self) -> u64 {
        self.dispatches.load(std::sync::atomic::Ordering::Relaxed)
    }

    pub(super) fn count_dispatch(&self) {
        self.dispatches.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }

    pub fn has_timestamps(&self) -> bool {
        self.features.contains(wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS)
    }

    /// Blocks until all submitted work is done; fails if the device
    /// rejected any of it (see `uncaptured`).
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| anyhow!("GPU did not finish its work: {e}"))?;
        if let Some(e) = self.uncaptured.lock().unwrap_or_else(|p| p.into_inner()).as_ref() {
            return Err(anyhow!(
                "the GPU rejected a pass, so the results would be wrong (a wgsph bug: please report it with the case): {e}"
            ));
        }
        Ok(())
    }

    pub fn encoder(&self, label: &str) -> wgpu::CommandEncoder {
        self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) })
    }

    pub fn submit(&self, encoder: wgpu::CommandEncoder) {
        self.queue.submit([encoder.finish()]);
    }
}
