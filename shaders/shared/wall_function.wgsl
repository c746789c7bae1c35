// Turbulent wall friction on the fluid layer next to a wall: a log-law wall
// function. At run-up scales the wall's viscous layer is far thinner than a
// particle, so the laminar viscosity between fluid and wall particles gives
// almost no shear; the log law gives the shear stress tau = rho u*^2 that
// the particle's slip velocity u at its distance y from the wall implies,
//   u / u* = ln(y u* / (nu + 0.3 ks u*)) / kappa + B      (kappa 0.41, B 5.2)
// (hydraulically smooth for ks = 0, fully rough for ks u*/nu >> 1), or the
// viscous sublayer u = u*^2 y / nu below y u*/nu = 11, where the two meet.
// The stress acts on the first fluid layer, whose mass per unit wall area is
// rho dx: a = -u*^2 / dx along the slip velocity, faded out between 1.25 dx
// and 1.75 dx from the nearest wall particle (the layer's centre is at dx:
// half a spacing above the wall surface, which is half a spacing above the
// first wall layer). The wall's normal is only used to take the slip
// velocity's tangential part; it is the direction of sum_w m_w grad W_iw.

const KAPPA: f32 = 0.41;
const LOG_B: f32 = 5.2;
const SUBLAYER_YPLUS: f32 = 11.0;

// What a fluid particle gathers of its wall neighbours.
struct WallSum {
    // sum_w m_w grad_i W_iw: points into the wall.
    grad: vecd,
    // sum_w W_iw v_w and sum_w W_iw: the wall's velocity at the particle.
    wv: vecd,
    w: f32,
    // The nearest wall particle's squared distance.
    r2: f32,
}

fn wall_sum_empty() -> WallSum {
    return WallSum(vecd(0.0), vecd(0.0), 0.0, 3.0e38);
}

fn wall_sum_add(s: ptr<function, WallSum>, r2: f32, m_grad: vecd, w: f32, v_w: vecd) {
    (*s).grad += m_grad;
    (*s).wv += w * v_w;
    (*s).w += w;
    (*s).r2 = min((*s).r2, r2);
}

// u* for slip speed u at distance y (fixed point: the log varies slowly, so
// each pass gains about a decimal).
fn shear_velocity(u: f32, y: f32, nu: f32, ks: f32) -> f32 {
    let sublayer = sqrt(nu * u / y);
    if y * sublayer / nu < SUBLAYER_YPLUS {
        return sublayer;
    }
    var us = u / 20.0;
    for (var k = 0; k < 6; k++) {
        us = u / (log(max(y * us / (nu + 0.3 * ks * us), 1.0)) / KAPPA + LOG_B);
    }
    return us;
}

// The wall function's acceleration of fluid particle velocity v_i (zero for
// ks < 0: off).
fn wall_friction(s: WallSum, v_i: vecd, dx: f32, ks: f32, nu: f32) -> vecd {
    if ks < 0.0 || s.w <= 0.0 {
        return vecd(0.0);
    }
    let r = sqrt(s.r2);
    let fade = clamp((1.75 * dx - r) / (0.5 * dx), 0.0, 1.0);
    let gl = length(s.grad);
    if fade == 0.0 || gl == 0.0 {
        return vecd(0.0);
    }
    let n = s.grad / gl;
    let v = v_i - s.wv / s.w;
    let vt = v - dot(v, n) * n;
    let u = length(vt);
    if u == 0.0 {
        return vecd(0.0);
    }
    let us = shear_velocity(u, max(r - 0.5 * dx, 0.25 * dx), nu, ks);
    return -(fade * us * us / (dx * u)) * vt;
}
