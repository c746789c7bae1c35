// Sort stage 3: each particle's id into its provisional slot of its cell's
// range, so the rank stage can read a cell's ids contiguously.

#import dispatch
#import particle

@group(0) @binding(0) var<storage, read> count_in: Count;
@group(0) @binding(1) var<storage, read> keys: array<u32>;
@group(0) @binding(2) var<storage, read> slots: array<u32>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> id: array<u32>;
@group(0) @binding(5) var<storage, read_write> cell_ids: array<u32>;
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
    cell_ids[cell_start[keys[i]] + slots[i]] = id[i];
}
