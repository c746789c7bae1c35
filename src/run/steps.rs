//! The step loop. The GPU runs batches of steps (as many as cannot pass the
//! next snapshot, frame or the end, when the scheme picks dt on the GPU);
//! after each batch the host reads the clock once: the steps' dts, the
//! probe rows due, and a stop if one was flagged.
use anyhow::Result;

use super::Run;
use crate::particles::Field;
use crate::sph::clock::MAX_BATCH;
use crate::sph::Diverged;

/// What the halo copies need before output: every field a probe, a
/// snapshot or a frame reads.
const OUTPUT_FIELDS: [Field; 6] =
    [Field::PosHi, Field::PosLo, Field::Vel, Field::Density, Field::Pressure, Field::Kind];

impl Run<'_> {
    /// Times within this of an output or the end count as reached: t
    /// accumulates rounding, and a step that lands on the end is an f32
    /// (a few 1e-8 of it short).
    pub(super) fn eps(&self) -> f64 {
        (1e-9 * self.case.time.end).max(1e-6 * self.summary.dt_max)
    }

    /// Steps to the case's end time.
    pub(super) fn advance_to_end(&mut self) -> Result<()> {
        let end = self.case.time.end;
        // What eps() is before the first step, also on a resumed run (the
        // same rows as the run left alone).
        self.state.clock.schedule_probes(self.gpu, self.case.output.probe_interval, 1e-9 * end);
        if !self.resumed {
            self.record_first_probe_row()?;
        }
        loop {
            self.read_back()?;
            self.write_due_outputs()?;
            if self.t >= end - self.eps() {
                return self.checkpoint_at_end();
            }
            if self.trial_done() {
                return Ok(());
            }
            self.checkpoint_if_due()?;
            self.record_batch()?;
        }
    }

    /// The clock at t = 0 with dt = 0: the first probe row, and the
    /// inundation maps' initial surface.
    fn record_first_probe_row(&mut self) -> Result<()> {
        let gpu = self.gpu;
        let mut enc = gpu.encoder("first probe row");
        self.state.clock.record_advance(gpu, &mut enc);
        if self.state.halo.is_some() {
            gpu.submit(enc);
            self.state.refresh(gpu, &OUTPUT_FIELDS)?;
            enc = gpu.encoder("first probe row");
        }
        self.probes.record_due(gpu, &mut enc, &self.state);
        if let Some(m) = &self.inundation {
            m.record_initial(gpu, &mut enc, &self.state);
        }
        gpu.submit(enc);
        Ok(())
    }

    /// What the GPU did since the last read: the steps' dts, the probe rows
    /// (written to probes.csv at the times they were sampled), a stop.
    fn read_back(&mut self) -> Result<()> {
        let tick = self.state.clock.read(self.gpu)?;
        let (t0, first) = (self.t, self.summary.steps);
        let mut after = Vec::with_capacity(tick.dts.len());
        for &dt in &tick.dts {
            let dt = dt as f64;
            self.t += dt;
            after.push(self.t);
            let s = &mut self.summary;
            s.steps += 1;
            s.dt_min = s.dt_min.min(dt);
            s.dt_max = s.dt_max.max(dt);
        }
        let indices: Vec<u32> = tick.rows.iter().map(|r| r.0).collect();
        for (&(_, step), values) in tick.rows.iter().zip(self.probes.rows(self.gpu, &self.state, &indices)?) {
            let at = if step as u64 == first { t0 } else { after[(step as u64 - first - 1) as usize] };
            if let Some(csv) = self.outputs.csv.as_mut() {
                csv.row(at, &values)?;
            }
            self.summary.probe_samples += 1;
        }
        if self.first_step_rss.is_none() && self.summary.steps > 0 {
            self.first_step_rss = crate::host_memory::resident().map(|r| r.0);
            self.warm = Some((std::time::Instant::now(), self.summary.steps));
        }
        if let Some(stop) = tick.stop {
            return Err(self.diverged(&self.scheme.stop_cause(stop)));
        }
        let rate = self.summary.steps as f64 / self.started.elapsed().as_secs_f64();
        self.bar.set_position((1000.0 * self.t / self.case.time.end) as u64);
        self.bar.set_message(format!("{:.4} s  {rate:.0} steps/s", self.t));
        Ok(())
    }

    /// The snapshot and frame due at the time read back.
    fn write_due_outputs(&mut self) -> Result<()> {
        let (t, eps) = (self.t, self.eps());
        let due = |c: &Option<super::outputs::Cadence>| c.as_ref().is_some_and(|c| c.due(t, eps));
        let (snapshot, frame) = (due(&self.outputs.snapshots), due(&self.outputs.frames));
        if self.state.halo.is_some() && (snapshot || frame) {
            self.state.refresh(self.gpu, &OUTPUT_FIELDS)?;
        }
        if snapshot {
            self.outputs.snapshot(&self.state, t)?;
            self.summary.snapshots += 1;
            self.outputs.snapshots.as_mut().expect("due").advance(t, eps);
        }
        if frame {
            self.outputs.frame(&self.state, self.summary.frames, t)?;
            self.summary.frames += 1;
            self.outputs.frames.as_mut().expect("due").advance(t, eps);
        }
        if snapshot || frame {
            self.write_summary()?;
        }
        Ok(())
    }

    /// Steps a submission: as many as cannot reach the next snapshot, frame,
    /// checkpoint or the end when the scheme bounds its dt and nothing
    /// between two steps needs the host (a piston's path, the ranks'
    /// halos); else one.
    /// A trial (`RunOptions::max_steps`) that has taken its steps.
    pub(super) fn trial_done(&self) -> bool {
        self.opts.max_steps.is_some_and(|m| self.summary.steps >= m)
    }

    fn batch(&self) -> u32 {
        let ceiling = self.scheme.dt_ceiling().filter(|_| self.comm.size() == 1 && self.pistons.is_none());
        let Some(c) = ceiling else { return 1 };
        let to_checkpoint = self.checkpoints.steps_left(self.summary.steps).unwrap_or(u64::MAX);
        let max_batch = self
            .opts
            .steps_per_submit
            .unwrap_or(MAX_BATCH)
            .clamp(1, MAX_BATCH)
            .min(to_checkpoint.min(MAX_BATCH as u64) as u32)
            .min(self.opts.max_steps.map_or(MAX_BATCH, |m| m.saturating_sub(self.summary.steps).max(1) as u32));
        let cadences = [&self.outputs.snapshots, &self.outputs.frames];
        let next = cadences.into_iter().flatten().map(|c| c.next()).fold(self.case.time.end, f64::min);
        (((next - self.eps() - self.t) / c).floor() as u32).clamp(1, max_batch)
    }

    /// Records and submits a batch of steps, each followed by the piston,
    /// the absorbing layers, the inundation maps and the probes due.
    fn record_batch(&mut self) -> Result<()> {
        let gpu = self.gpu;
        let batch = self.batch();
        // Within a longer batch no step can reach the end: no limit.
        let limit = if batch == 1 { self.case.time.end - self.t } else { f64::INFINITY };
        let mut enc = gpu.encoder("steps");
        for _ in 0..batch {
            enc = match self.scheme.record_step(gpu, enc, &mut self.state, limit) {
                Ok(enc) => enc,
                Err(e) => match e.downcast::<Diverged>() {
                    Ok(d) => return Err(self.diverged(&d)),
                    Err(e) => return Err(e),
                },
            };
            if let Some(p) = &mut self.pistons {
                gpu.submit(enc);
                let dt = self.state.clock.now(gpu)?.dt as f64;
                enc = gpu.encoder("piston");
                p.advance(gpu, &mut enc, &self.state, self.t + dt)?;
            }
            if let Some(d) = &self.damping {
                d.record(gpu, &mut enc, &self.state);
            }
            if let Some(m) = &self.inundation {
                m.record(gpu, &mut enc, &self.state);
            }
            if self.state.halo.is_some() {
                gpu.submit(enc);
                if self.state.clock.now(gpu)?.due == 1 {
                    self.state.refresh(gpu, &OUTPUT_FIELDS)?;
                }
                enc = gpu.encoder("probes");
            }
            self.probes.record_due(gpu, &mut enc, &self.state);
        }
        gpu.submit(enc);
        self.summary.step_batches += 1;
        Ok(())
    }

    fn diverged(&self, cause: &dyn std::fmt::Display) -> anyhow::Error {
        anyhow::anyhow!(
            "run diverged at step {}, t = {:.6} s: {cause}; the outputs written so far are kept in {}",
            self.summary.steps + 1,
            self.t,
            self.out.display()
        )
    }
}
