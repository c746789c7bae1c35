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

// The displacement disp of a particle at d_near from its nearest wall
// particle (within dx), lifted along the walls' summed normal to keep it
// WALL_GAP dx off their line, at most 0.2 dx a step. The kernel's gradient
// vanishes as a particle meets a wall particle, so the pressure does not
// hold it there: the bottom row of a deep, moving column settled onto the
// one-layer floor and slipped through it.
const WALL_GAP: f32 = 0.4;

fn keep_off_walls(disp: vecd, normal: vecd, d_near: vecd) -> vecd {
    let len = length(normal);
    if len == 0.0 {
        return disp;
    }
    let n = normal / len;
    let lift = WALL_GAP * prm.dx - dot(d_near + disp, n);
    return disp + clamp(lift, 0.0, 0.2 * prm.dx) * n;
}

// Particle i's velocity change from a collision with fluid particle j at
// d = x_i - x_j, r = |d|, relative velocity dv = v_i - v_j (MPS's collision
// model, Lee et al. 2011): closer than half a spacing and approaching, half
// the normal approach, times (1 + e), goes to each, so the pair parts at e
// times its approach speed and keeps its momentum.
const COLLISION_DISTANCE: f32 = 0.5;
const RESTITUTION: f32 = 0.2;

fn collision_term(d: vecd, r: f32, dv: vecd) -> vecd {
    if r >= COLLISION_DISTANCE * prm.dx {
        return vecd(0.0);
    }
    let n = d / r;
    let approach = dot(dv, n);
    return -0.5 * (1.0 + RESTITUTION) * min(approach, 0.0) * n;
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
