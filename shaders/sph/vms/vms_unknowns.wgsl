// The VMS block vector and the particle arrays: `pack` writes the solver's
// initial guess (the last pressure as q = dt p / rho0, v^n), after moving
// the rows `vms_diagonal` found unable to hold a pressure (`FORM_FREE`:
// fluid behind a thin front, dry walls) to the free surface (here, since
// `vms_diagonal` reads the classes at the neighbours); `unpack` takes the
// solution: v^{n+1} for fluid in the system, p = rho0 q / dt for q rows
// (0 elsewhere) and the step's displacement dt v^{n+1} for the drift.

#import dispatch
#import particle
#import vms

@group(0) @binding(0) var<storage, read> count: Count;
@group(0) @binding(1) var<storage, read> prm: Isph;
@group(0) @binding(2) var<storage, read> kind: array<u32>;
@group(0) @binding(3) var<storage, read_write> row_class: array<u32>;
@group(0) @binding(4) var<storage, read_write> x: array<f32>;
@group(0) @binding(5) var<storage, read_write> pressure: array<f32>;
@group(0) @binding(6) var<storage, read_write> vel: array<vecd>;
@group(0) @binding(7) var<storage, read_write> disp: array<vecd>;
@group(0) @binding(8) var<storage, read> form: array<u32>;

@compute @workgroup_size(WG)
fn pack(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= count.n {
        return;
    }
    let o = i * STRIDE;
    var cls = row_class[i];
    // A row without q this step may hold last step's form.
    if has_q(cls) && form[i] == FORM_FREE && !is_halo(count, i) {
        cls = ROW_SURFACE;
        row_class[i] = cls;
    }
    x[o] = select(0.0, prm.dt * pressure[i] / prm.rho0, has_q(cls));
    let v = select(vecd(0.0), vel[i], has_v(kind[i], cls));
    for (var a = 0u; a < DIM; a++) {
        x[o + 1u + a] = v[a];
    }
    disp[i] = vecd(0.0);
}

@compute @workgroup_size(WG)
fn unpack(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || is_halo(count, i) {
        return;
    }
    let o = i * STRIDE;
    let cls = row_class[i];
    pressure[i] = select(0.0, prm.rho0 * x[o] / prm.dt, has_q(cls));
    if has_v(kind[i], cls) {
        var v = vecd(0.0);
        for (var a = 0u; a < DIM; a++) {
            v[a] = x[o + 1u + a];
        }
        vel[i] = v;
        disp[i] = prm.dt * v;
    } else {
        disp[i] = vecd(0.0);
    }
}
