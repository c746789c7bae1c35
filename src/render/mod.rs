//! Headless rendering of the particle set straight from its GPU arrays into
//! an offscreen texture (no window, no display server): disks in 2D, shaded
//! sphere impostors with depth in 3D, coloured by a field through a
//! perceptual colormap, walls in grey, with a colour bar, the field's range
//! and name and the simulation time drawn into the image.
mod colormap;

use anyhow::{anyhow, Result};
use bytemuck::{Pod, Zeroable};
use glam::{DMat4, DVec3};

pub use crate::case::{Colormap, RenderField};

use crate::gpu::{shaders, Gpu, Kernel};
use crate::io::{text_width, Image};
use crate::linalg::{Reducer, Reduction};
use crate::particles::{CountUniform, ParticleSet};
use crate::Dim;

/// An image of `width` x `height` fits this GPU's textures and read-back
/// buffer.
pub fn check_size(gpu: &Gpu, width: u32, height: u32) -> Result<()> {
    let most = gpu.limits.max_texture_dimension_2d;
    anyhow::ensure!(
        width <= most && height <= most,
        "a {width}x{height} image is larger than this GPU's textures ({most} pixels a side, \
         max_texture_dimension_2d): render at most {most}x{most}"
    );
    let bytes = 4 * width.next_multiple_of(64) as u64 * height as u64;
    anyhow::ensure!(
        bytes <= gpu.limits.max_buffer_size,
        "a {width}x{height} image needs {bytes} bytes to read back, more than this GPU's largest buffer ({}): \
         render a smaller image",
        gpu.limits.max_buffer_size
    );
    Ok(())
}

impl RenderField {
    fn id(self) -> u32 {
        match self {
            RenderField::Speed => 0,
            RenderField::Pressure => 1,
            RenderField::Density => 2,
            RenderField::Kind => 3,
        }
    }

    fn label(self) -> &'static str {
        match self {
            RenderField::Speed => "SPEED M/S",
            RenderField::Pressure => "PRESSURE PA",
            RenderField::Density => "DENSITY KG/M3",
            RenderField::Kind => "KIND",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Camera {
    /// 2D: the box lo..hi fitted into the image, aspect kept.
    Fit { lo: [f64; 2], hi: [f64; 2] },
    /// 3D: a perspective camera (absolute coordinates, z up).
    Perspective { position: [f64; 3], target: [f64; 3], fov_deg: f64 },
}

#[derive(Debug, Clone)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub field: RenderField,
    pub colormap: Colormap,
    /// Fixed colour range; automatic (fluid min..max) when None.
    pub range: Option<[f32; 2]>,
    pub camera: Camera,
    /// Particle radius [m], usually dx/2.
    pub radius: f64,
    /// Simulation time written into the image.
    pub time: f64,
}

/// Width of the legend strip at the right of the image.
const LEGEND: u32 = 130;
const COLOUR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ViewUniform {
    view: [[f32; 4]; 4],
    proj: [[f32; 4]; 4],
    radius: f32,
    lo: f32,
    hi: f32,
    field: u32,
    spheres: u32,
    _pad: [u32; 3],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct RangeParams {
    field: u32,
    _pad: [u32; 3],
}

pub struct Renderer {
    dim: Dim,
    pipeline: wgpu::RenderPipeline,
    range_kernel: Kernel,
    reducer: Reducer,
    range_lo: wgpu::Buffer,
    range_hi: wgpu::Buffer,
    n: u32,
}

impl Renderer {
    /// A renderer for sets of `n` particles in `dim` dimensions.
    pub fn new(gpu: &Gpu, dim: Dim, n: u32) -> Result<Self> {
        let wgsl = shaders::compose("render_particles", dim, 64)?;
        let scope = gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = gpu.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("render_particles"),
            source: wgpu::ShaderSource::Wgsl(wgsl.into()),
        });
        let pipeline = gpu.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("render_particles"),
            layout: None,
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOUR,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(anyhow!("particle render pipeline failed to build: {e}"));
        }
        Ok(Self {
            dim,
            pipeline,
            range_kernel: Kernel::new(gpu, "render_range", "main", dim, 64, &[])?,
            reducer: Reducer::new(gpu, n)?,
            range_lo: gpu.storage("render range lo", n as u64 * 4)?,
            range_hi: gpu.storage("render range hi", n as u64 * 4)?,
            n,
        })
    }

    /// The colour range of the fluid for `field` (two floats read back).
    fn auto_range(&self, gpu: &Gpu, set: &ParticleSet, field: RenderField) -> Result<[f32; 2]> {
        if field == RenderField::Kind {
            return Ok([0.0, 1.0]);
        }
        let prm = gpu.params("render range params", &RangeParams { field: field.id(), _pad: [0; 3] });
        let count = gpu.params("render count", &CountUniform::new(set.n));
        let b = &set.bufs;
        let mut enc = gpu.encoder("render range");
        self.range_kernel.run(
            gpu,
            &mut enc,
            &[
                ("count_in", &count),
                ("prm_in", &prm),
                ("vel", &b.vel),
                ("pressure", &b.pressure),
                ("density", &b.density),
                ("kind", &b.kind),
                ("lo", &self.range_lo),
                ("hi", &self.range_hi),
            ],
            set.n,
        );
        gpu.submit(enc);
        let lo = self.reducer.compute(gpu, Reduction::Min, &self.range_lo, None)?;
        let hi = self.reducer.compute(gpu, Reduction::Max, &self.range_hi, None)?;
        if lo > hi {
            return Ok([0.0, 1.0]);
        }
        Ok(if hi > lo { [lo, hi] } else { [lo - 0.5, hi + 0.5] })
    }

    fn matrices(&self, frame: &Frame, origin: [f64; 3], aspect: f64) -> (DMat4, DMat4) {
        match &frame.camera {
            Camera::Fit { lo, hi } => {
                let (lx, ly) = (lo[0] - origin[0], lo[1] - origin[1]);
                let (hx, hy) = (hi[0] - origin[0], hi[1] - origin[1]);
                let (cx, cy) = (0.5 * (lx + hx), 0.5 * (ly + hy));
                let (mut w, mut h) = (hx - lx + 2.0 * frame.radius, hy - ly + 2.0 * frame.radius);
                if w / h > aspect {
                    h = w / aspect;
                } else {
                    w = h * aspect;
                }
                let view = DMat4::from_translation(DVec3::new(-cx, -cy, 0.0));
                (view, DMat4::orthographic_rh(-0.5 * w, 0.5 * w, -0.5 * h, 0.5 * h, -1.0, 1.0))
            }
            Camera::Perspective { position, target, fov_deg } => {
                let o = DVec3::from(origin);
                let eye = DVec3::from(*position) - o;
                let at = DVec3::from(*target) - o;
                let dist = (at - eye).length().max(1e-9);
                let view = DMat4::look_at_rh(eye, at, DVec3::Z);
                (view, DMat4::perspective_rh(fov_deg.to_radians(), aspect, 1e-3 * dist, 1e3 * dist))
            }
        }
    }

    /// Renders `set` into an image (reads back only the image).
    pub fn render(&self, gpu: &Gpu, set: &ParticleSet, frame: &Frame) -> Result<Image> {
        anyhow::ensure!(set.n <= self.n && set.dim == self.dim, "renderer built for another particle set");
        anyhow::ensure!(frame.width > LEGEND + 16 && frame.height >= 64, "image must be at least {}x64", LEGEND + 17);
        check_size(gpu, frame.width, frame.height)?;
        let range = match frame.range {
            Some(r) => r,
            None => self.auto_range(gpu, set, frame.field)?,
        };
        let (vw, vh) = (frame.width - LEGEND, frame.height);
        let (view, proj) = self.matrices(frame, set.origin, vw as f64 / vh as f64);
        let uniform = ViewUniform {
            view: view.as_mat4().to_cols_array_2d(),
            proj: proj.as_mat4().to_cols_array_2d(),
            radius: frame.radius as f32,
            lo: range[0],
            hi: range[1],
            field: frame.field.id(),
            spheres: u32::from(self.dim == Dim::Three),
            _pad: [0; 3],
        };
        let ubuf = gpu.params("render view", &uniform);
        let lut = gpu.storage_init("colormap", &frame.colormap.table())?;
        let b = &set.bufs;
        let layout = self.pipeline.get_bind_group_layout(0);
        let entries: Vec<_> = [&ubuf, &lut, &b.pos_hi, &b.pos_lo, &b.vel, &b.pressure, &b.density, &b.kind]
            .iter()
            .enumerate()
            .map(|(i, buf)| wgpu::BindGroupEntry { binding: i as u32, resource: buf.as_entire_binding() })
            .collect();
        let bind = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("render"),
            layout: &layout,
            entries: &entries,
        });
        let size = wgpu::Extent3d { width: frame.width, height: frame.height, depth_or_array_layers: 1 };
        let texture = |format, usage| {
            gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("frame"),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let colour = texture(COLOUR, wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC);
        let depth = texture(DEPTH, wgpu::TextureUsages::RENDER_ATTACHMENT);
        let colour_view = colour.create_view(&Default::default());
        let depth_view = depth.create_view(&Default::default());
        let mut enc = gpu.encoder("render");
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("particles"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &colour_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::WHITE),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &depth_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_viewport(0.0, 0.0, vw as f32, vh as f32, 0.0, 1.0);
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.draw(0..6, 0..set.n);
        }
        let row = (4 * frame.width).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame readback"),
            size: row as u64 * frame.height as u64,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        enc.copy_texture_to_buffer(
            colour.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &staging,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: None },
            },
            size,
        );
        gpu.submit(enc);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        gpu.wait()?;
        rx.recv().map_err(|_| anyhow!("frame was never mapped"))?.map_err(|e| anyhow!("frame readback failed: {e}"))?;
        let data = staging.get_mapped_range(..).map_err(|e| anyhow!("frame readback failed: {e:?}"))?;
        let mut img = Image::new(frame.width, frame.height, [255, 255, 255]);
        for y in 0..frame.height as usize {
            for x in 0..frame.width as usize {
                let s = y * row as usize + 4 * x;
                let d = 3 * (y * frame.width as usize + x);
                img.rgb[d..d + 3].copy_from_slice(&data[s..s + 3]);
            }
        }
        drop(data);
        staging.unmap();
        legend(&mut img, frame, range);
        Ok(img)
    }
}

fn number(v: f32) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-2..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
    }
}

/// Colour bar with its range, the field's name and the time.
fn legend(img: &mut Image, frame: &Frame, range: [f32; 2]) {
    let black = [0, 0, 0];
    let (x0, top, bottom) = (frame.width as i64 - LEGEND as i64 + 20, 40i64, frame.height as i64 - 40);
    for y in top..=bottom {
        let t = (bottom - y) as f64 / (bottom - top).max(1) as f64;
        let c = frame.colormap.rgb8((t * 255.0).round() as usize);
        for x in x0..x0 + 24 {
            img.put(x, y, c);
        }
    }
    img.text(&number(range[1]), x0 - 4, top - 20, 2, false, black);
    img.text(&number(range[0]), x0 - 4, bottom + 8, 2, false, black);
    let label = frame.field.label();
    img.text(label, x0 + 60, (top + bottom) / 2 + text_width(label, 2) as i64 / 2, 2, true, black);
    img.text(&format!("T = {:.4} S", frame.time), 10, 10, 2, false, black);
}
