// Absorbing layers: the velocity of each own fluid particle inside a zone
// is multiplied by exp(-strength t^2 dt), t rising from 0 where the zone
// starts (x0) to 1 at its outer end (x1). Unconditionally stable, and
// smooth where the zone begins, so the layer itself reflects little.

#import dispatch
#import particle
#import clock

struct Zones {
    // Per zone: x0, x1 (relative to the particles' origin), strength, unused.
    zone: array<vec4<f32>, 4>,
    count: u32,
}

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> zones: Zones;
@group(0) @binding(2) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(3) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(4) var<storage, read> kind: array<u32>;
@group(0) @binding(5) var<storage, read_write> vel: array<vecd>;
@group(0) @binding(6) var<storage, read> clock: Clock;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> count: Count;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    count = count_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || kind[i] != KIND_FLUID || is_halo(count, i) {
        return;
    }
    let x = pos_hi[i][0] + pos_lo[i][0];
    var rate = 0.0;
    for (var k = 0u; k < zones.count; k++) {
        let z = zones.zone[k];
        let t = clamp((x - z.x) / (z.y - z.x), 0.0, 1.0);
        rate += z.z * t * t;
    }
    if rate > 0.0 {
        vel[i] *= exp(-rate * clock.dt);
    }
}
