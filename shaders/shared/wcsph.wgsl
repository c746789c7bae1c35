// WCSPH parameters and the Tait equation of state. Mirrors
// `sph::wcsph::Params`.

struct Wcsph {
    gravity: vec4<f32>,
    inv_h: f32,
    norm: f32,
    support2: f32,
    h: f32,
    c0: f32,
    rho0: f32,
    // Tait B = c0^2 rho0 / gamma.
    b: f32,
    nu: f32,
    delta: f32,
    alpha: f32,
    // Regulariser 0.01 h^2 of 1/r^2 terms.
    eta2: f32,
    max_speed: f32,
    dx: f32,
    // Wall-function roughness ks (< 0: no wall function).
    wall_ks: f32,
    _pad0: f32,
    _pad1: f32,
}

const GAMMA: f32 = 7.0;

fn tait_pressure(rho: f32) -> f32 {
    let r = rho / prm.rho0;
    let r2 = r * r;
    let r4 = r2 * r2;
    return prm.b * (r4 * r2 * r - 1.0);
}

fn tait_density(p: f32) -> f32 {
    return prm.rho0 * pow(max(p / prm.b + 1.0, 1e-3), 1.0 / GAMMA);
}
