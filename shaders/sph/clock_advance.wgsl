// The end of a step whose dt the host wrote (one thread): `advanced`.

#import advance

@group(0) @binding(0) var<storage, read_write> clock: Clock;
@group(0) @binding(1) var<storage, read> schedule: Schedule;
@group(0) @binding(2) var<storage, read_write> dt_log: array<f32>;
@group(0) @binding(3) var<storage, read_write> sample_steps: array<u32>;

@compute @workgroup_size(1)
fn main() {
    clock = advanced(clock, schedule);
}
