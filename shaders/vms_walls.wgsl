// After `vms_unknowns::unpack`: no penetration for a fluid particle closer
// than dx to wall particles (on the lattice none is): it loses the velocity
// component into them along their weighted normal, and its displacement
// follows. A one-layer wall's pressure stops a thin, fast film only when
// it is already inside the kernel's near field.

#import dispatch
#import particle
#import ds
#import neighbours
#import vms

@group(0) @binding(0) var<storage, read> grid: Grid;
@group(0) @binding(1) var<storage, read> count: Count;
@group(0) @binding(2) var<storage, read> prm: Isph;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> kind: array<u32>;
@group(0) @binding(7) var<storage, read> row_class: array<u32>;
@group(0) @binding(8) var<storage, read_write> vel: array<vecd>;
@group(0) @binding(9) var<storage, read_write> disp: array<vecd>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || is_halo(count, i) || !has_v(kind[i], row_class[i]) {
        return;
    }
    let hi = pos_hi[i];
    let lo = pos_lo[i];
    let c = cell_of(hi + lo);
    var normal = vecd(0.0);
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            if kind[j] == KIND_FLUID {
                continue;
            }
            let d = ds_diff(hi, lo, pos_hi[j], pos_lo[j]);
            let r2 = dot(d, d);
            if r2 >= prm.dx * prm.dx || r2 == 0.0 {
                continue;
            }
            let rr = sqrt(r2);
            normal += (1.0 - rr / prm.dx) / rr * d;
        }
    }
    let len = length(normal);
    if len > 0.0 {
        let n = normal / len;
        let v = vel[i] - min(dot(vel[i], n), 0.0) * n;
        vel[i] = v;
        disp[i] = prm.dt * v;
    }
}
