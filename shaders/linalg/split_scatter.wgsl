// Field split, out: the field's preconditioned entries into z.

#import dispatch
#import split

@group(0) @binding(0) var<storage, read> split: Split;
@group(0) @binding(1) var<storage, read> field: array<f32>;
@group(0) @binding(2) var<storage, read_write> z: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i < split.n {
        z[i * split.stride + split.component] = field[i];
    }
}
