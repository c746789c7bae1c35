// Sort stage 5: reorder every particle array in one pass,
// dst[i] = src[perm[i]] (one dispatch instead of one an array).

#import dispatch
#import particle

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> perm: array<u32>;
@group(0) @binding(2) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(3) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(4) var<storage, read> vel: array<vecd>;
@group(0) @binding(5) var<storage, read> density: array<f32>;
@group(0) @binding(6) var<storage, read> pressure: array<f32>;
@group(0) @binding(7) var<storage, read> mass: array<f32>;
@group(0) @binding(8) var<storage, read> kind: array<u32>;
@group(0) @binding(9) var<storage, read> id: array<u32>;
@group(0) @binding(10) var<storage, read_write> pos_hi_out: array<vecd>;
@group(0) @binding(11) var<storage, read_write> pos_lo_out: array<vecd>;
@group(0) @binding(12) var<storage, read_write> vel_out: array<vecd>;
@group(0) @binding(13) var<storage, read_write> density_out: array<f32>;
@group(0) @binding(14) var<storage, read_write> pressure_out: array<f32>;
@group(0) @binding(15) var<storage, read_write> mass_out: array<f32>;
@group(0) @binding(16) var<storage, read_write> kind_out: array<u32>;
@group(0) @binding(17) var<storage, read_write> id_out: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> count: Count;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    count = count_in;
    let i = flat_index(wid, nwg, lid);
    if i >= count.n {
        return;
    }
    let s = perm[i];
    pos_hi_out[i] = pos_hi[s];
    pos_lo_out[i] = pos_lo[s];
    vel_out[i] = vel[s];
    density_out[i] = density[s];
    pressure_out[i] = pressure[s];
    mass_out[i] = mass[s];
    kind_out[i] = kind[s];
    id_out[i] = id[s];
}
