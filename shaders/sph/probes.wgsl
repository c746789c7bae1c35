// Probes, one workgroup each (fixed-order tree reductions, so the values
// repeat bit for bit):
//  - pressure (or one velocity component) at a point: Shepard
//    interpolation from fluid particles, sum p_f W V_f / sum W V_f with
//    V_f = m_f / rho_f;
//  - discharge through the plane x = pos.x (y in pos.y..pos.z in 3D): the
//    x-flux of the own fluid particles within dx/2 of it, sum V u_x / dx;
//  - water level at a gauge: scanning up from the probe's bottom in steps
//    of dx/4, the first height where the water's share of the space that
//    walls beside the gauge leave, (f_fluid + f_ground) / (1 - f_beside),
//    drops from at least 1/2 to below it (interpolated linearly between
//    those two samples). f are kernel-summed volume fractions, sum V_j W
//    with the rest volume V = m / rho0 (a summation density falls short at
//    a free surface, which would lift the level); wall particles up to the
//    gauge's ground (the surface of the static wall under it, half a
//    spacing over its top particles, found at the start) are ground and
//    count as full; higher ones (a wall face beside the gauge, a paddle
//    passing over it) only take their space out (at most 3/4 of it: inside
//    a wall the share is the water's over a quarter). So the bed under
//    thin water counts as full (one-layer walls too), and no wall lifts the
//    level. Spray and overhangs above the water
//    column do not count; a dry bed reads its wall layers' top (0 with no
//    wall under the gauge), a single layer of particles about dx;
//  - extremes over a horizontal region (every particle visited: probes run
//    at output intervals only), NaN when there is none: the wet/dry front,
//    the farthest first-axis coordinate of a fluid particle inside it in
//    the wave's direction; the runup, the highest wall particle inside it
//    wet by the region's connected water — a fluid particle within 1.2 dx
//    that stands at least `film` above it, has another fluid particle
//    within the kernel support 2h (a lone drop interacts with no other
//    water) and is joined to the region's lowest water (the fluid within 2h
//    of the lowest fluid particle's height) through fluid particles of the
//    region 2h apart or closer (a splash that has left the film is not the
//    shoreline; water resting on the ground is a spacing off its top wall
//    layer, the next wall column up a slope is 1.4 spacings off) — whose
//    ground the host places half a spacing above it. Not the highest fluid
//    particle: a runup tongue one particle thin slides half sunk into the
//    wall layers (the wall's pressure is extrapolated from the tongue's
//    own, near zero), so its height misplaces the shoreline by up to half a
//    spacing. The joining marks the region's fluid particles in `reached`
//    (bit `bit` a runup probe), a flood fill over the probe's list of them
//    that sweeps until a sweep reaches none new (the set is the same
//    whatever the order, so the value repeats).
// Probe positions are relative to the domain origin; `pos.w` holds the
// level probe's bottom; a runup region is lo = pos.xy, hi = pos.zw (x only
// in 2D).

#import dispatch
#import particle
#import ds
#import neighbours
#import wendland
#import clock

struct ProbeDef {
    pos: vec4<f32>,
    kind: u32,
    // Extremes (runup, front): the coordinate and whether its largest (1)
    // or smallest (0) value is wanted.
    axis: u32,
    largest: u32,
    // Level gauges: the height up to which wall particles are ground.
    ground: f32,
    // Runup: its bit in `reached`, its list's first slot in `film_list`,
    // the least water depth over wet ground.
    bit: u32,
    list: u32,
    film: f32,
    _pad: u32,
}

struct Params {
    inv_h: f32,
    norm: f32,
    support2: f32,
    dx: f32,
    inv_rho0: f32,
    // 1: sample only when the clock has a row due, into that row of the
    // ring; 0: sample now into row 0.
    gated: u32,
    probes: u32,
    ring: u32,
}

const PROBE_PRESSURE: u32 = 0u;
const PROBE_EXTREME: u32 = 2u;
const PROBE_VELOCITY: u32 = 3u;
const PROBE_DISCHARGE: u32 = 4u;
const PROBE_RUNUP: u32 = 5u;
const NONE: f32 = -3.0e38;

@group(0) @binding(0) var<storage, read> grid_in: Grid;
@group(0) @binding(1) var<storage, read> prm_in: Params;
@group(0) @binding(2) var<storage, read> probes: array<ProbeDef>;
@group(0) @binding(3) var<storage, read> cell_start: array<u32>;
@group(0) @binding(4) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(5) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(6) var<storage, read> density: array<f32>;
@group(0) @binding(7) var<storage, read> pressure: array<f32>;
@group(0) @binding(8) var<storage, read> mass: array<f32>;
@group(0) @binding(9) var<storage, read> kind: array<u32>;
@group(0) @binding(10) var<storage, read_write> values: array<f32>;
@group(0) @binding(11) var<storage, read> count_in: Count;
@group(0) @binding(12) var<storage, read> vel: array<vecd>;
@group(0) @binding(13) var<storage, read> clock: Clock;
@group(0) @binding(14) var<storage, read_write> reached: array<atomic<u32>>;
@group(0) @binding(15) var<storage, read_write> film_list: array<u32>;
// Private copies of the read-only structs (see shared/cells.wgsl).
var<private> grid: Grid;
var<private> count: Count;
var<private> prm: Params;

var<workgroup> red_a: array<f32, WG>;
var<workgroup> red_b: array<f32, WG>;
var<workgroup> list_n: atomic<u32>;
var<workgroup> list_len: u32;
var<workgroup> grew: atomic<u32>;
var<workgroup> grew_any: u32;

// Shepard sums of the pressure, or of velocity component `axis` when
// `of_velocity`.
fn shepard_sums(p: vecd, t: u32, of_velocity: bool, axis: u32) -> vec2<f32> {
    var acc = vec2<f32>(0.0);
    if t >= grid.n_strips {
        return acc;
    }
    let r = strip_range(cell_of(p), t);
    for (var j = r.x; j < r.y; j++) {
        if kind[j] != KIND_FLUID {
            continue;
        }
        let d = p - pos_hi[j] - pos_lo[j];
        let r2 = dot(d, d);
        if r2 < prm.support2 {
            let wv = wendland(sqrt(r2), prm.inv_h, prm.norm) * mass[j] / density[j];
            let f = select(pressure[j], vel[j][axis], of_velocity);
            acc += vec2<f32>(f * wv, wv);
        }
    }
    return acc;
}

// The water's share from the sums of fluid and ground (`water`) and of the
// walls beside (`beside`).
fn share(water: f32, beside: f32) -> f32 {
    return water / max(1.0 - beside, 0.25);
}

// The share at p (as `level_run` sums it).
fn fraction(p: vecd, ground: f32) -> f32 {
    var f = vec2<f32>(0.0);
    let c = cell_of(p);
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            let k = kind[j];
            if k != KIND_FLUID && k != KIND_WALL {
                continue;
            }
            let q = pos_hi[j] + pos_lo[j];
            let d = p - q;
            let r2 = dot(d, d);
            if r2 < prm.support2 {
                let w = wendland(sqrt(r2), prm.inv_h, prm.norm) * mass[j] * prm.inv_rho0;
                f[u32(k == KIND_WALL && q[DIM - 1u] > ground)] += w;
            }
        }
    }
    return share(f.x, f.y);
}

// Sum of V u_x / dx over the own fluid particles within dx/2 of x = x0 (and
// with y in y0..y1 in 3D).
fn discharge(x0: f32, y0: f32, y1: f32, t: u32) -> f32 {
    var q = 0.0;
    for (var j = t; j < count.n; j += WG) {
        if kind[j] != KIND_FLUID || is_halo(count, j) {
            continue;
        }
        let p = pos_hi[j] + pos_lo[j];
        var inside = abs(p[0] - x0) < 0.5 * prm.dx;
        if DIM == 3u {
            inside = inside && p[1] >= y0 && p[1] <= y1;
        }
        if inside {
            q += mass[j] / density[j] * vel[j][0];
        }
    }
    return q / prm.dx;
}

// Whether a fluid particle other than `own` lies within the kernel's
// support of q: one that interacts with no other fluid is a lone drop.
fn has_fluid_neighbour(q: vecd, own: u32) -> bool {
    let c = cell_of(q);
    let r2max = prm.support2;
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var k = r.x; k < r.y; k++) {
            let d = q - pos_hi[k] - pos_lo[k];
            if k != own && kind[k] == KIND_FLUID && dot(d, d) < r2max {
                return true;
            }
        }
    }
    return false;
}

fn in_region(p: vecd, lo: vec2<f32>, hi: vec2<f32>) -> bool {
    var inside = true;
    for (var a = 0u; a + 1u < DIM; a++) {
        inside = inside && p[a] >= lo[a] && p[a] <= hi[a];
    }
    return inside;
}

// Whether fluid particle j is marked joined for `def` (only particles of
// its region are: others may hold a mark from an earlier sample).
fn joined(def: ProbeDef, j: u32, q: vecd) -> bool {
    return (atomicLoad(&reached[j]) & def.bit) != 0u && in_region(q, def.pos.xy, def.pos.zw);
}

// The smallest `x` over the workgroup (in red_b), for every thread.
fn group_min(x: f32, t: u32) -> f32 {
    red_b[t] = x;
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if t < s {
            red_b[t] = min(red_b[t], red_b[t + s]);
        }
        workgroupBarrier();
    }
    return workgroupUniformLoad(&red_b[0]);
}

// Lists the region's fluid particles (halo copies too: they carry the film
// across a rank's edge), unmarked; returns their lowest height (-NONE when
// there are none).
fn list_region(def: ProbeDef, t: u32) -> f32 {
    if t == 0u {
        atomicStore(&list_n, 0u);
    }
    workgroupBarrier();
    var low = -NONE;
    for (var j = t; j < count.n; j += WG) {
        let p = pos_hi[j] + pos_lo[j];
        if kind[j] == KIND_FLUID && in_region(p, def.pos.xy, def.pos.zw) {
            atomicAnd(&reached[j], ~def.bit);
            film_list[def.list + atomicAdd(&list_n, 1u)] = j;
            low = min(low, p[DIM - 1u]);
        }
    }
    workgroupBarrier();
    if t == 0u {
        list_len = atomicLoad(&list_n);
    }
    return group_min(low, t);
}

// Whether a marked fluid particle of the region lies within 2h of q.
fn touches_joined(def: ProbeDef, q: vecd) -> bool {
    let c = cell_of(q);
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var k = r.x; k < r.y; k++) {
            let p = pos_hi[k] + pos_lo[k];
            let d = q - p;
            if kind[k] == KIND_FLUID && dot(d, d) < prm.support2 && joined(def, k, p) {
                return true;
            }
        }
    }
    return false;
}

// Marks the region's fluid joined to its lowest water: the seeds within 2h
// of the lowest height, then sweeps of the list until one marks nothing.
fn mark_joined(def: ProbeDef, low: f32, t: u32) {
    let n = workgroupUniformLoad(&list_len);
    let reach = sqrt(prm.support2);
    for (var s = t; s < n; s += WG) {
        let j = film_list[def.list + s];
        if (pos_hi[j] + pos_lo[j])[DIM - 1u] < low + reach {
            atomicOr(&reached[j], def.bit);
        }
    }
    loop {
        if t == 0u {
            atomicStore(&grew, 0u);
        }
        storageBarrier();
        workgroupBarrier();
        for (var s = t; s < n; s += WG) {
            let j = film_list[def.list + s];
            if (atomicLoad(&reached[j]) & def.bit) == 0u && touches_joined(def, pos_hi[j] + pos_lo[j]) {
                atomicOr(&reached[j], def.bit);
                atomicStore(&grew, 1u);
            }
        }
        storageBarrier();
        workgroupBarrier();
        if t == 0u {
            grew_any = atomicLoad(&grew);
        }
        if workgroupUniformLoad(&grew_any) == 0u {
            break;
        }
    }
}

// A wall particle with water on it: a joined fluid particle within 1.2 dx,
// at least `film` above it, not alone.
fn wet(def: ProbeDef, p: vecd) -> bool {
    let c = cell_of(p);
    let r2max = 1.44 * prm.dx * prm.dx;
    for (var s = 0u; s < grid.n_strips; s++) {
        let r = strip_range(c, s);
        for (var j = r.x; j < r.y; j++) {
            let q = pos_hi[j] + pos_lo[j];
            let d = p - q;
            if kind[j] == KIND_FLUID && dot(d, d) < r2max && q[DIM - 1u] - p[DIM - 1u] >= def.film
                && joined(def, j, q) && has_fluid_neighbour(q, j) {
                return true;
            }
        }
    }
    return false;
}

// The largest of s * x[axis] (s = +-1) over the region's fluid particles,
// or over its wall particles wet by joined water (`wetted`).
fn extreme(def: ProbeDef, s: f32, wetted: bool, t: u32) -> f32 {
    var m = NONE;
    let of_kind = select(KIND_FLUID, KIND_WALL, wetted);
    for (var j = t; j < count.n; j += WG) {
        if kind[j] != of_kind || is_halo(count, j) {
            continue;
        }
        let p = pos_hi[j] + pos_lo[j];
        if in_region(p, def.pos.xy, def.pos.zw) && s * p[def.axis] > m && (!wetted || wet(def, p)) {
            m = s * p[def.axis];
        }
    }
    return m;
}

fn level_samples(bottom: f32) -> u32 {
    let top = f32(ivecd_of(grid.dims)[DIM - 1u]) / grid.inv_edge;
    return u32(max((top - bottom) / (0.25 * prm.dx), 1.0));
}

// A thread's run of consecutive level samples: the candidates of a cell
// are read once for all its samples in the run (each sample still sums its
// own cell's strips in their order, as `fraction` does).
const RUN: u32 = 16u;

var<workgroup> run_last: array<f32, WG>;

// Shares at samples k0 .. k0 + RUN - 1 (0 past `samples`).
fn level_run(p0: vecd, bottom: f32, ground: f32, k0: u32, samples: u32) -> array<f32, RUN> {
    let v = DIM - 1u;
    let step = 0.25 * prm.dx;
    var f: array<f32, RUN>;
    var beside: array<f32, RUN>;
    var row: array<i32, RUN>;
    for (var i = 0u; i < RUN; i++) {
        var p = p0;
        p[v] = bottom + f32(k0 + i) * step;
        row[i] = cell_of(p)[v];
        f[i] = 0.0;
        beside[i] = 0.0;
    }
    let last = min(k0 + RUN, samples) - 1u - k0;
    var c = cell_of(p0);
    for (var r = row[0]; r <= row[last]; r++) {
        c[v] = r;
        for (var s = 0u; s < grid.n_strips; s++) {
            let range = strip_range(c, s);
            for (var j = range.x; j < range.y; j++) {
                let k = kind[j];
                if k != KIND_FLUID && k != KIND_WALL {
                    continue;
                }
                let q = pos_hi[j] + pos_lo[j];
                let vj = mass[j] * prm.inv_rho0;
                let is_beside = k == KIND_WALL && q[v] > ground;
                for (var i = 0u; i < RUN; i++) {
                    var p = p0;
                    p[v] = bottom + f32(k0 + i) * step;
                    let d = p - q;
                    let r2 = dot(d, d);
                    if row[i] == r && i <= last && r2 < prm.support2 {
                        let w = wendland(sqrt(r2), prm.inv_h, prm.norm) * vj;
                        if is_beside {
                            beside[i] += w;
                        } else {
                            f[i] += w;
                        }
                    }
                }
            }
        }
    }
    for (var i = 0u; i < RUN; i++) {
        f[i] = share(f[i], beside[i]);
    }
    return f;
}

// The lowest sample index above the bottom where the fraction drops below
// 1/2 from at least 1/2 one sample down (a bottom buried under terrain
// scans up through the empty ground to its wall layers first), `samples`
// when there is none. Windows of WG runs go up the column until one holds
// the crossing.
fn level_crossing(p0: vecd, bottom: f32, ground: f32, t: u32) -> f32 {
    let samples = level_samples(bottom);
    var below = 0.0;
    var found = f32(samples);
    for (var w = 0u; w * WG * RUN < samples; w++) {
        let k0 = (w * WG + t) * RUN;
        var f: array<f32, RUN>;
        if k0 < samples {
            f = level_run(p0, bottom, ground, k0, samples);
        }
        run_last[t] = f[RUN - 1u];
        workgroupBarrier();
        var prev = select(run_last[max(t, 1u) - 1u], below, t == 0u);
        var first = f32(samples);
        for (var i = 0u; i < RUN; i++) {
            let k = k0 + i;
            if k >= 1u && k < samples && f[i] < 0.5 && prev >= 0.5 && f32(k) < first {
                first = f32(k);
            }
            prev = f[i];
        }
        below = run_last[WG - 1u];
        found = group_min(first, t);
        if found < f32(samples) {
            break;
        }
    }
    return found;
}

@compute @workgroup_size(WG)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    grid = grid_in;
    count = count_in;
    prm = prm_in;
    if prm_in.gated == 1u && clock.due == 0u {
        return;
    }
    let probe = probes[flat_group(wid, nwg)];
    let p = vecd_of(probe.pos);
    let is_velocity = probe.kind == PROBE_VELOCITY;
    let is_pressure = probe.kind == PROBE_PRESSURE || is_velocity;
    let is_runup = probe.kind == PROBE_RUNUP;
    let is_extreme = probe.kind == PROBE_EXTREME || is_runup;
    let is_sum = probe.kind == PROBE_DISCHARGE;
    let sign = select(-1.0, 1.0, probe.largest == 1u);
    if is_pressure {
        let s = shepard_sums(p, lid, is_velocity, probe.axis);
        red_a[lid] = s.x;
        red_b[lid] = s.y;
    } else if is_sum {
        red_a[lid] = discharge(probe.pos.x, probe.pos.y, probe.pos.z, lid);
    } else if is_extreme {
        if is_runup {
            let low = list_region(probe, lid);
            if low < -NONE {
                mark_joined(probe, low, lid);
            }
        }
        red_a[lid] = extreme(probe, sign, is_runup, lid);
    } else {
        red_a[lid] = level_crossing(p, probe.pos.w, probe.ground, lid);
    }
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if lid < s {
            if is_pressure {
                red_a[lid] += red_a[lid + s];
                red_b[lid] += red_b[lid + s];
            } else if is_sum {
                red_a[lid] += red_a[lid + s];
            } else if is_extreme {
                red_a[lid] = max(red_a[lid], red_a[lid + s]);
            } else {
                red_a[lid] = min(red_a[lid], red_a[lid + s]);
            }
        }
        workgroupBarrier();
    }
    if lid == 0u {
        var value = 0.0;
        if is_pressure {
            if red_b[0] > 0.0 {
                value = red_a[0] / red_b[0];
            }
        } else if is_sum {
            value = red_a[0];
        } else if is_extreme {
            value = select(bitcast<f32>(0x7fc00000u), sign * red_a[0], red_a[0] > NONE);
        } else {
            // Linear between the last sample inside and the first outside,
            // so that waves lower than the sampling step still register; a
            // column with no water or wall at all reads 0.
            let step = 0.25 * prm.dx;
            var q = p;
            q[DIM - 1u] = probe.pos.w + (red_a[0] - 1.0) * step;
            let inside = fraction(q, probe.ground);
            q[DIM - 1u] += step;
            let outside = fraction(q, probe.ground);
            let s = clamp((inside - 0.5) / (inside - outside), 0.0, 1.0);
            value = select((red_a[0] - 1.0 + s) * step, 0.0, red_a[0] >= f32(level_samples(probe.pos.w)));
        }
        let row = select(0u, (clock.samples - 1u) % prm.ring, prm.gated == 1u);
        values[row * prm.probes + flat_group(wid, nwg)] = value;
    }
}
