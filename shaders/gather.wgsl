// Sort stage 5: reorder one particle array, dst[i] = src[perm[i]], for
// elements of WORDS 32-bit words (1: scalars, 2: vec2, 4: vec3 padded).

#import dispatch
#import particle

override WORDS: u32 = 1u;

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> perm: array<u32>;
@group(0) @binding(2) var<storage, read> src: array<u32>;
@group(0) @binding(3) var<storage, read_write> dst: array<u32>;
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
    let s = perm[i] * WORDS;
    let d = i * WORDS;
    for (var w = 0u; w < WORDS; w++) {
        dst[d + w] = src[s + w];
    }
}
