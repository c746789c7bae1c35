// Folds a solve's increment into its double-single iterate: (hi, lo) += d,
// then d = 0 is left to the host (a buffer clear). hi is the f32 rounding of
// hi + lo, so `hi` alone is the iterate an f32 reader wants; lo carries the
// bits f32 drops, which the extended residual b - A hi - A lo keeps.
// `op.slot` picks a runtime 1.0 from `coef` (see shared/ds.wgsl).

#import dispatch

struct Op {
    n: u32,
    slot: u32,
}

@group(0) @binding(0) var<storage, read> op: Op;
@group(0) @binding(1) var<storage, read> coef: array<f32>;
@group(0) @binding(2) var<storage, read> d: array<f32>;
@group(0) @binding(3) var<storage, read_write> hi: array<f32>;
@group(0) @binding(4) var<storage, read_write> lo: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= op.n {
        return;
    }
    let one = coef[op.slot];
    // Knuth's two-sum of hi and d, then lo added and renormalised.
    let a = hi[i];
    let b = d[i];
    let s = a + b;
    let bb = s * one - a;
    let e = (a - (s - bb) * one) + (b - bb);
    let t = e + lo[i];
    let h = s + t;
    hi[i] = h;
    lo[i] = t - (h * one - s);
}
