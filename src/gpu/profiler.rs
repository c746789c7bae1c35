//! GPU time of recorded work: timestamp queries around it when the device has
//! them inside encoders, wall-clock time around submit-and-wait otherwise.
use std::time::Instant;

use anyhow::Result;

use super::Gpu;

/// Timestamps per profiled submission: begin, end and the marks between.
const CAPACITY: u32 = 32;

pub struct Profiler {
    queries: Option<(wgpu::QuerySet, wgpu::Buffer)>,
}

impl Profiler {
    pub fn new(gpu: &Gpu) -> Self {
        let queries = gpu.has_timestamps().then(|| {
            let set = gpu.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("profiler"),
                ty: wgpu::QueryType::Timestamp,
                count: CAPACITY,
            });
            let resolve = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("profiler resolve"),
                size: 8 * CAPACITY as u64,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            (set, resolve)
        });
        Self { queries }
    }

    /// "timestamps" or "wall clock": how `time` measures.
    pub fn method(&self) -> &'static str {
        if self.queries.is_some() {
            "timestamps"
        } else {
            "wall clock"
        }
    }

    /// Seconds the GPU spent on the work `record` puts into one encoder.
    pub fn time(&self, gpu: &Gpu, record: impl FnOnce(&mut wgpu::CommandEncoder)) -> Result<f64> {
        let stages = self.time_stages(gpu, |enc, _| record(enc))?;
        Ok(stages.iter().map(|(_, t)| t).sum())
    }

    /// As `time`, split at the marks `record` sets: the seconds of each stage
    /// up to its mark, and of the rest as "end". Without timestamps the
    /// marks are ignored and the whole time is reported as "end".
    pub fn time_stages(
        &self,
        gpu: &Gpu,
        record: impl FnOnce(&mut wgpu::CommandEncoder, &mut dyn FnMut(&mut wgpu::CommandEncoder, &'static str)),
    ) -> Result<Vec<(&'static str, f64)>> {
        let mut encoder = gpu.encoder("profiled");
        match &self.queries {
            Some((set, resolve)) => {
                let mut labels = Vec::new();
                encoder.write_timestamp(set, 0);
                record(&mut encoder, &mut |enc, label| {
                    if labels.len() + 2 < CAPACITY as usize {
                        labels.push(label);
                        enc.write_timestamp(set, labels.len() as u32);
                    }
                });
                labels.push("end");
                let count = labels.len() as u32 + 1;
                encoder.write_timestamp(set, count - 1);
                encoder.resolve_query_set(set, 0..count, resolve, 0);
                gpu.submit(encoder);
                let ticks: Vec<u64> = gpu.read(resolve, count as usize)?;
                let period = gpu.queue.get_timestamp_period() as f64 * 1e-9;
                Ok(labels
                    .into_iter()
                    .zip(ticks.windows(2))
                    .map(|(l, w)| (l, w[1].saturating_sub(w[0]) as f64 * period))
                    .collect())
            }
            None => {
                gpu.wait()?;
                record(&mut encoder, &mut |_, _| {});
                let t0 = Instant::now();
                gpu.submit(encoder);
                gpu.wait()?;
                Ok(vec![("end", t0.elapsed().as_secs_f64())])
            }
        }
    }
}
