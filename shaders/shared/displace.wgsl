// The corrector's displacement of a fluid particle, shared by ISPH
// (`isph_correct`) and VMS (`vms_displace`); reads `prm: Isph`.

#import isph

// Wall particle j's term in the no-penetration normal at d = x_i - x_j,
// r = |d|: only walls closer than dx (on the lattice none is) count.
fn wall_normal_term(d: vecd, r: f32) -> vecd {
    return max(1.0 - r / prm.dx, 0.0) / r * d;
}

// v without its component into the walls along their summed normal: the
// pressure alone does not stop a thin, fast film at a wall.
fn no_penetration(v: vecd, normal: vecd) -> vecd {
    let len = length(normal);
    if len > 0.0 {
        let n = normal / len;
        return v - min(dot(v, n), 0.0) * n;
    }
    return v;
}

// Lind's shifting dr = -A h |v| dt grad C (C = sum_j V_j W_ij), capped at
// 0.2 dx. Callers keep it off the free surface: there grad C points out
// of the fluid and its tangential part vanishes, so it would only inflate
// the surface.
fn lind_shift(v: vecd, grad_c: vecd) -> vecd {
    var shift = -prm.shift * prm.h * length(v) * prm.dt * grad_c;
    let cap = 0.2 * prm.dx;
    let len = length(shift);
    if len > cap {
        shift *= cap / len;
    }
    return shift;
}
