//! A compute kernel: one entry point of one composed shader, its pipeline,
//! and dispatches split to the device's per-dimension workgroup limit.
use std::sync::Mutex;

use anyhow::{anyhow, Result};

use super::{shaders, Gpu};
use crate::Dim;

/// Bind groups kept per kernel: a step binds the same buffers every time
/// (two sets with the sort's bank swap), so they are made once.
const CACHED_BIND_GROUPS: usize = 16;

pub struct Kernel {
    /// The shader's bindings in group 0, by binding number (naga's reading).
    bindings: Vec<Binding>,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    workgroup: u32,
    label: String,
    bind_groups: Mutex<Vec<(Vec<wgpu::Buffer>, wgpu::BindGroup)>>,
}

/// Workgroup grid (x, y) covering `groups` workgroups with at most
/// `max_per_dim` per dimension; shaders flatten it with `flat_group`.
pub fn dispatch_size(groups: u32, max_per_dim: u32) -> (u32, u32) {
    if groups <= max_per_dim {
        (groups, 1)
    } else {
        (max_per_dim, groups.div_ceil(max_per_dim))
    }
}

impl Kernel {
    /// Builds `entry` of `shaders/<file>.wgsl` for `dim` with workgroup size
    /// `workgroup` and override constants `constants`.
    pub fn new(
        gpu: &Gpu,
        file: &str,
        entry: &str,
        dim: Dim,
        workgroup: u32,
        constants: &[(&str, f64)],
    ) -> Result<Self> {
        let label = format!("{file}::{entry} ({}D)", dim.n());
        let wgsl = shaders::compose(file, dim, workgroup)?;
        let bindings = reflect(&wgsl).map_err(|e| anyhow!("kernel {label}: {e}"))?;
        let scope = gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let desc = wgpu::ShaderModuleDescriptor { label: Some(&label), source: wgpu::ShaderSource::Wgsl(wgsl.into()) };
        // SAFETY: every loop in shaders/ is a `for` over a finite range (the
        // counters are bounded by array lengths or constants), so none can
        // spin forever; bounds checks stay on. wgpu's loop bounding adds a
        // 64-bit counter to every neighbour loop: 15-20 % of a WCSPH force
        // pass on lavapipe.
        let checks = wgpu::ShaderRuntimeChecks { force_loop_bounding: false, ..wgpu::ShaderRuntimeChecks::checked() };
        let module = unsafe { gpu.device.create_shader_module_trusted(desc, checks) };
        let pipeline = gpu.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(&label),
            layout: None,
            module: &module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                zero_initialize_workgroup_memory: false,
            },
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(anyhow!("kernel {label} failed to build: {e}"));
        }
        let layout = pipeline.get_bind_group_layout(0);
        Ok(Self { bindings, pipeline, layout, workgroup, label, bind_groups: Mutex::new(Vec::new()) })
    }

    /// Binds whole buffers to bindings 0, 1, 2, … in order, each named as the
    /// shader names that binding: a name that differs (a binding moved in
    /// the WGSL, or a buffer out of place here) or a buffer that cannot hold
    /// one element is a bug, caught on the first dispatch. The last few bind
    /// groups are reused.
    #[track_caller]
    pub fn bind(&self, gpu: &Gpu, named: &[(&str, &wgpu::Buffer)]) -> wgpu::BindGroup {
        let mut cache = self.bind_groups.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, group)) = cache.iter().find(|(key, _)| key.iter().eq(named.iter().map(|(_, b)| *b))) {
            return group.clone();
        }
        // Checked when a group is made: a cached one was checked with these
        // buffers in this order, which fixes their names.
        self.check(named);
        let entries: Vec<_> = named
            .iter()
            .enumerate()
            .map(|(i, (_, b))| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect();
        let group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&self.label),
            layout: &self.layout,
            entries: &entries,
        });
        if cache.len() == CACHED_BIND_GROUPS {
            cache.remove(0);
        }
        cache.push((named.iter().map(|(_, b)| (*b).clone()).collect(), group.clone()));
        group
    }

    /// Panics (at the caller) when `named` does not match the shader's
    /// bindings by name, or a buffer is smaller than one element.
    #[track_caller]
    fn check(&self, named: &[(&str, &wgpu::Buffer)]) {
        let given: Vec<(&str, u64)> = named.iter().map(|(n, b)| (*n, b.size())).collect();
        if let Some(e) = mismatch(&self.bindings, &given) {
            panic!("{}: {e}", self.label);
        }
    }

    /// Runs `groups` workgroups in `pass`.
    pub fn dispatch_groups(&self, gpu: &Gpu, pass: &mut wgpu::ComputePass, bind: &wgpu::BindGroup, groups: u32) {
        if groups == 0 {
            return;
        }
        let (x, y) = dispatch_size(groups, gpu.limits.max_compute_workgroups_per_dimension);
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, bind, &[]);
        pass.dispatch_workgroups(x, y, 1);
        gpu.count_dispatch();
    }

    /// Runs one thread per element for `n` elements.
    pub fn dispatch(&self, gpu: &Gpu, pass: &mut wgpu::ComputePass, bind: &wgpu::BindGroup, n: u32) {
        self.dispatch_groups(gpu, pass, bind, n.div_ceil(self.workgroup));
    }

    /// Binds and dispatches in a pass of its own.
    #[track_caller]
    pub fn run(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, buffers: &[(&str, &wgpu::Buffer)], n: u32) {
        let bind = self.bind(gpu, buffers);
        let mut pass = encoder
            .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(&self.label), timestamp_writes: None });
        self.dispatch(gpu, &mut pass, &bind, n);
    }

    /// As `run`, with a workgroup count instead of an element count.
    #[track_caller]
    pub fn run_groups(
        &self,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        buffers: &[(&str, &wgpu::Buffer)],
        groups: u32,
    ) {
        let bind = self.bind(gpu, buffers);
        let mut pass = encoder
            .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(&self.label), timestamp_writes: None });
        self.dispatch_groups(gpu, &mut pass, &bind, groups);
    }
}

/// One binding of a kernel's group 0 as the shader declares it.
#[derive(Debug, Clone, PartialEq)]
struct Binding {
    name: String,
    /// Bytes of one element (arrays) or of the whole struct.
    stride: u32,
}

/// Why buffers `given` (name, bytes), bound in order, do not fit `declared`.
fn mismatch(declared: &[Binding], given: &[(&str, u64)]) -> Option<String> {
    let names_match = given.len() <= declared.len() && declared.iter().zip(given).all(|(d, g)| d.name == g.0);
    if !names_match {
        let declared: Vec<&str> = declared.iter().map(|b| b.name.as_str()).collect();
        let given: Vec<&str> = given.iter().map(|g| g.0).collect();
        return Some(format!("bound {given:?}, the shader declares {declared:?}"));
    }
    let small = given.iter().zip(declared).find(|(g, d)| g.1 < d.stride as u64)?;
    Some(format!("`{}` is {} bytes, less than one element ({} bytes)", small.0 .0, small.0 .1, small.1.stride))
}

/// The group-0 bindings of a composed shader, in binding order, read by
/// naga (so the Rust side can be checked against what the shader declares).
fn reflect(wgsl: &str) -> Result<Vec<Binding>> {
    let module = naga::front::wgsl::parse_str(wgsl).map_err(|e| anyhow!("{}", e.emit_to_string(wgsl)))?;
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).map_err(|e| anyhow!("layout: {e}"))?;
    let mut out: Vec<(u32, Binding)> = Vec::new();
    for (_, var) in module.global_variables.iter() {
        let Some(rb) = &var.binding else { continue };
        if rb.group != 0 {
            continue;
        }
        let ty = &module.types[var.ty];
        let stride = match ty.inner {
            naga::TypeInner::Array { stride, .. } => stride,
            _ => layouter[var.ty].size,
        };
        let name = var.name.clone().unwrap_or_default();
        out.push((rb.binding, Binding { name, stride }));
    }
    out.sort_by_key(|(b, _)| *b);
    for (k, (b, binding)) in out.iter().enumerate() {
        if *b != k as u32 {
            return Err(anyhow!(
                "binding numbers must run 0, 1, 2, … without gaps: `{}` is @binding({b})",
                binding.name
            ));
        }
    }
    Ok(out.into_iter().map(|(_, b)| b).collect())
}

#[cfg(test)]
mod tests {
    use super::{dispatch_size, mismatch, reflect};
    use crate::gpu::shaders::{compose, kernel_names};
    use crate::Dim;

    #[test]
    fn every_kernel_declares_its_bindings_in_order() {
        for name in kernel_names() {
            for dim in [Dim::Two, Dim::Three] {
                let b = reflect(&compose(name, dim, 64).unwrap()).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert!(!b.is_empty() && b.iter().all(|b| b.stride > 0 && !b.name.is_empty()), "{name}: {b:?}");
            }
        }
    }

    /// Two bindings swapped in the WGSL (or two buffers swapped in Rust)
    /// no longer match the names the Rust side binds: every bind panics.
    #[test]
    fn a_swapped_binding_is_caught() {
        let src = compose("wcsph_forces", Dim::Two, 64).unwrap();
        let rust = reflect(&src).unwrap();
        let given: Vec<(&str, u64)> = rust.iter().map(|b| (b.name.as_str(), 1 << 20)).collect();
        assert_eq!(mismatch(&rust, &given), None);
        let swapped = src
            .replace("@binding(4)", "@binding(X)")
            .replace("@binding(5)", "@binding(4)")
            .replace("@binding(X)", "@binding(5)");
        let e = mismatch(&reflect(&swapped).unwrap(), &given).expect("the swap is caught");
        assert!(e.contains("pos_hi") && e.contains("pos_lo"), "{e}");
        let short: Vec<(&str, u64)> = given.iter().map(|g| (g.0, 4)).collect();
        assert!(mismatch(&rust, &short).unwrap().contains("less than one element"));
    }

    #[test]
    fn dispatch_splits_past_the_limit() {
        assert_eq!(dispatch_size(0, 65535), (0, 1));
        assert_eq!(dispatch_size(65535, 65535), (65535, 1));
        assert_eq!(dispatch_size(65536, 65535), (65535, 2));
        let (x, y) = dispatch_size(1_000_000, 65535);
        assert!(x * y >= 1_000_000 && x * (y - 1) < 1_000_000);
    }
}
