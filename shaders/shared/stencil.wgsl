// A level of the cell multigrid: a box of cells keyed like the background
// grid (key = sum c[a] strides[a]), each row a stencil of couplings to the
// cells within `radius` along every axis, index k = sum (o[a] + radius)
// w^a for offset o, w = 2 radius + 1 (3^d couplings for radius 1, the
// index `stencil_offset` and `stencil_index` use).
// The box may be a window (a rank's layers and their halo) of the whole
// level: cells are named by their coordinates in the whole level, keyed
// within the window. Kernels that build a `Level` of their own leave
// `origin` zero and `whole` unset (a box that is the whole level).
// Mirrors `linalg::multigrid::LevelUniform`.

struct Level {
    // The window's cells along each axis, and its first cell in the whole level.
    dims: vec4<i32>,
    strides: vec4<u32>,
    origin: vec4<i32>,
    // The whole level's cells along each axis.
    whole: vec4<i32>,
    n: u32,
    // Jacobi damping on this level.
    omega: f32,
    // Scale of the correction prolonged onto this level from the next.
    scale: f32,
    // Stencil entries per cell: (2 radius + 1)^DIM.
    stencil: u32,
    radius: u32,
}

fn offset_of(k: u32, radius: u32) -> ivecd {
    let w = 2u * radius + 1u;
    var o = ivecd(0);
    var rem = k;
    for (var a = 0u; a < DIM; a++) {
        o[a] = i32(rem % w) - i32(radius);
        rem /= w;
    }
    return o;
}

fn index_of(o: ivecd, radius: u32) -> u32 {
    let w = 2u * radius + 1u;
    var k = 0u;
    var m = 1u;
    for (var a = 0u; a < DIM; a++) {
        k += u32(o[a] + i32(radius)) * m;
        m *= w;
    }
    return k;
}

// Whether every component of o lies within the radius.
fn within(o: ivecd, radius: u32) -> bool {
    return all(abs(o) <= ivecd(i32(radius)));
}

fn stencil_offset(k: u32) -> ivecd {
    return offset_of(k, 1u);
}

fn stencil_index(o: ivecd) -> u32 {
    return index_of(o, 1u);
}

// Whether the cell at whole-level coordinates c lies in the window.
fn level_inside(lv: Level, c: ivecd) -> bool {
    let w = c - ivecd_of(lv.origin);
    return all(w >= ivecd(0)) && all(w < ivecd_of(lv.dims));
}

// Whether the cell at c lies in the whole level.
fn level_in_whole(lv: Level, c: ivecd) -> bool {
    return all(c >= ivecd(0)) && all(c < ivecd_of(lv.whole));
}

// The window key of the cell at whole-level coordinates c (inside it).
fn level_key(lv: Level, c: ivecd) -> u32 {
    let s = uvecd_of(lv.strides);
    let w = c - ivecd_of(lv.origin);
    var k = 0u;
    for (var a = 0u; a < DIM; a++) {
        k += u32(w[a]) * s[a];
    }
    return k;
}

// The whole-level coordinates of the window's cell `key`.
fn level_cell(lv: Level, key: u32) -> ivecd {
    let s = uvecd_of(lv.strides);
    let d = ivecd_of(lv.dims);
    var c = ivecd(0);
    for (var a = 0u; a < DIM; a++) {
        c[a] = i32(key / s[a]) % d[a];
    }
    return c + ivecd_of(lv.origin);
}
