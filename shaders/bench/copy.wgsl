// dst = src in 16-byte words: the bench's compute-kernel bandwidth baseline
// (what a kernel that only streams memory reaches on this device).

#import dispatch
#import particle

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> src: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read_write> dst: array<vec4<u32>>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> count: Count;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    count = count_in;
    let i = flat_index(wid, nwg, lid);
    if i < count.n {
        dst[i] = src[i];
    }
}
