// Transfers between the particle unknowns and the finest cell level, one
// thread per cell over its contiguous range of sorted rows (no atomics,
// a fixed summation order); only free rows take part:
//   restrict: cells[c] = sum of r_i over the free rows i of cell c
//   prolong:  z_i += scale * cells[c] for the free rows i of cell c

#import dispatch
#import transfer

@group(0) @binding(0) var<storage, read> tr: Transfer;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> row_class: array<u32>;
@group(0) @binding(3) var<storage, read> from_vec: array<f32>;
@group(0) @binding(4) var<storage, read_write> to_vec: array<f32>;

@compute @workgroup_size(WG)
fn restrict_sum(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let c = flat_index(wid, nwg, lid);
    if c >= tr.n_cells {
        return;
    }
    var sum = 0.0;
    for (var i = cell_start[c]; i < cell_start[c + 1u]; i++) {
        if row_class[i] >= tr.free_row {
            sum += from_vec[i];
        }
    }
    to_vec[c] = sum;
}

@compute @workgroup_size(WG)
fn prolong(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let c = flat_index(wid, nwg, lid);
    if c >= tr.n_cells {
        return;
    }
    let e = tr.scale * from_vec[c];
    for (var i = cell_start[c]; i < cell_start[c + 1u]; i++) {
        if row_class[i] >= tr.free_row {
            to_vec[i] += e;
        }
    }
}
