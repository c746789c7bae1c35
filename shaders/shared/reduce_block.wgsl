// One block of a deterministic reduction: ITEMS * WG elements of `a`
// (those below `level.n`) folded in a fixed tree. The including kernel
// declares `level: Level` and `a: array<f32>`; `reduce.wgsl` writes one
// partial per block, a kernel that needs one value (`clock_dt.wgsl`)
// folds the last block itself.

struct Level {
    n: u32,
}

const ITEMS: u32 = 4u;
const OP_SUM: u32 = 0u;
const OP_MAX: u32 = 1u;
const OP_MIN: u32 = 2u;

var<workgroup> tmp: array<f32, WG>;

fn identity(op: u32) -> f32 {
    if op == OP_MAX {
        return -3.4028235e38;
    }
    if op == OP_MIN {
        return 3.4028235e38;
    }
    return 0.0;
}

fn combine(op: u32, x: f32, y: f32) -> f32 {
    if op == OP_MAX {
        return max(x, y);
    }
    if op == OP_MIN {
        return min(x, y);
    }
    return x + y;
}

// Tree over the workgroup: every thread gets the block's result.
fn tree(op: u32, v: f32, lid: u32) -> f32 {
    tmp[lid] = v;
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if lid < s {
            tmp[lid] = combine(op, tmp[lid], tmp[lid + s]);
        }
        workgroupBarrier();
    }
    return tmp[0];
}

fn fold(op: u32, g: u32, lid: u32) -> f32 {
    var acc = identity(op);
    for (var k = 0u; k < ITEMS; k++) {
        let i = (g * ITEMS + k) * WG + lid;
        if i < level.n {
            acc = combine(op, acc, a[i]);
        }
    }
    return acc;
}
