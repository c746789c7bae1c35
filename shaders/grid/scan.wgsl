// Exclusive prefix sum of u32, one level of the multi-level scan
// (`grid::Scan`): `scan_blocks` scans each block of WG elements in place and
// writes the block totals to `sums` (the next level); `add_sums` adds the
// scanned totals of the next level back to each block.

#import dispatch

struct Level {
    n: u32,
}

@group(0) @binding(0) var<storage, read> level: Level;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;

var<workgroup> tmp: array<u32, WG>;

@compute @workgroup_size(WG)
fn scan_blocks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let g = flat_group(wid, nwg);
    let i = g * WG + lid;
    var v = 0u;
    if i < level.n {
        v = data[i];
    }
    tmp[lid] = v;
    workgroupBarrier();
    // Hillis-Steele inclusive scan in workgroup memory.
    for (var off = 1u; off < WG; off = off * 2u) {
        var t = 0u;
        if lid >= off {
            t = tmp[lid - off];
        }
        workgroupBarrier();
        tmp[lid] += t;
        workgroupBarrier();
    }
    if i < level.n {
        data[i] = tmp[lid] - v;
    }
    if lid == WG - 1u {
        sums[g] = tmp[lid];
    }
}

@compute @workgroup_size(WG)
fn add_sums(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let g = flat_group(wid, nwg);
    let i = g * WG + lid;
    if i < level.n {
        data[i] += sums[g];
    }
}
