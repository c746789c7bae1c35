// Symplectic position Verlet (as in DualSPHysics) for fluid particles; walls
// stay put. `predict`: half step from n with the rates at n, keeping v^n,
// rho^n. `correct`: full step with the rates at n+1/2:
//   v^{n+1} = v^n + dt a^{n+1/2},  x^{n+1} = x^{n+1/2} + dt/2 v^{n+1},
//   rho^{n+1} = rho^n + dt drho^{n+1/2},  p from the Tait EOS.

#import dispatch
#import particle
#import ds
#import wcsph
#import clock

@group(0) @binding(0) var<storage, read> count: Count;
@group(0) @binding(1) var<storage, read> prm: Wcsph;
@group(0) @binding(2) var<storage, read> kind: array<u32>;
@group(0) @binding(3) var<storage, read> acc: array<vecd>;
@group(0) @binding(4) var<storage, read> drho: array<f32>;
@group(0) @binding(5) var<storage, read_write> pos_hi: array<vecd>;
@group(0) @binding(6) var<storage, read_write> pos_lo: array<vecd>;
@group(0) @binding(7) var<storage, read_write> vel: array<vecd>;
@group(0) @binding(8) var<storage, read_write> density: array<f32>;
@group(0) @binding(9) var<storage, read_write> pressure: array<f32>;
@group(0) @binding(10) var<storage, read_write> vel_n: array<vecd>;
@group(0) @binding(11) var<storage, read_write> rho_n: array<f32>;
@group(0) @binding(12) var<storage, read> clock: Clock;

fn drift(i: u32, d: vecd) {
    let p = ds_add(pos_hi[i], pos_lo[i], d, count.one);
    pos_hi[i] = p.hi;
    pos_lo[i] = p.lo;
}

@compute @workgroup_size(WG)
fn predict(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || kind[i] != KIND_FLUID {
        return;
    }
    let h = 0.5 * clock.dt;
    let v = vel[i];
    let rho = density[i];
    vel_n[i] = v;
    rho_n[i] = rho;
    drift(i, h * v);
    vel[i] = v + h * acc[i];
    let r = rho + h * drho[i];
    density[i] = r;
    pressure[i] = tait_pressure(r);
}

@compute @workgroup_size(WG)
fn correct(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = flat_index(wid, nwg, lid);
    if i >= count.n || kind[i] != KIND_FLUID {
        return;
    }
    let v = vel_n[i] + clock.dt * acc[i];
    vel[i] = v;
    drift(i, 0.5 * clock.dt * v);
    let r = rho_n[i] + clock.dt * drho[i];
    density[i] = r;
    pressure[i] = tait_pressure(r);
}
