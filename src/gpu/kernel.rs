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
        Ok(Self { pipeline, layout, workgroup, label, bind_groups: Mutex::new(Vec::new()) })
    }

    /// Binds whole buffers to bindings 0, 1, 2, … in order; the last few
    /// bind groups are reused.
    pub fn bind(&self, gpu: &Gpu, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        let mut cache = self.bind_groups.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, group)) = cache.iter().find(|(key, _)| key.iter().eq(buffers.iter().copied())) {
            return group.clone();
        }
        let entries: Vec<_> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect();
        let group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(&self.label),
            layout: &self.layout,
            entries: &entries,
        });
        if cache.len() == CACHED_BIND_GROUPS {
            cache.remove(0);
        }
        cache.push((buffers.iter().map(|b| (*b).clone()).collect(), group.clone()));
        group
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
    pub fn run(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, buffers: &[&wgpu::Buffer], n: u32) {
        let bind = self.bind(gpu, buffers);
        let mut pass = encoder
            .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(&self.label), timestamp_writes: None });
        self.dispatch(gpu, &mut pass, &bind, n);
    }

    /// As `run`, with a workgroup count instead of an element count.
    pub fn run_groups(&self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, buffers: &[&wgpu::Buffer], groups: u32) {
        let bind = self.bind(gpu, buffers);
        let mut pass = encoder
            .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(&self.label), timestamp_writes: None });
        self.dispatch_groups(gpu, &mut pass, &bind, groups);
    }
}

#[cfg(test)]
mod tests {
    use super::dispatch_size;

    #[test]
    fn dispatch_splits_past_the_limit() {
        assert_eq!(dispatch_size(0, 65535), (0, 1));
        assert_eq!(dispatch_size(65535, 65535), (65535, 1));
        assert_eq!(dispatch_size(65536, 65535), (65535, 2));
        let (x, y) = dispatch_size(1_000_000, 65535);
        assert!(x * y >= 1_000_000 && x * (y - 1) < 1_000_000);
    }
}
