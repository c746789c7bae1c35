// Field split, in: the field's entries of r divided by its rows' scale.

#import dispatch
#import split

@group(0) @binding(0) var<storage, read> split: Split;
@group(0) @binding(1) var<storage, read> scale: array<f32>;
@group(0) @binding(2) var<storage, read> r: array<f32>;
@group(0) @binding(3) var<storage, read_write> field: array<f32>;

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i < split.n {
        field[i] = r[i * split.stride + split.component] / scale[i];
    }
}
