// A level of the cell multigrid: a box of cells keyed like the background
// grid (key = sum c[a] strides[a]), each row a 3^d stencil of couplings to
// the neighbouring cells, index k = sum (o[a] + 1) 3^a for offset o.
// Mirrors `linalg::multigrid::LevelUniform`.

struct Level {
    dims: vec4<i32>,
    strides: vec4<u32>,
    n: u32,
    // Jacobi damping on this level.
    omega: f32,
    // Scale of the correction prolonged onto this level from the next.
    scale: f32,
    // Stencil entries per cell: 3^DIM.
    stencil: u32,
}

fn stencil_offset(k: u32) -> ivecd {
    var o = ivecd(0);
    var rem = k;
    for (var a = 0u; a < DIM; a++) {
        o[a] = i32(rem % 3u) - 1;
        rem /= 3u;
    }
    return o;
}

fn stencil_index(o: ivecd) -> u32 {
    var k = 0u;
    var m = 1u;
    for (var a = 0u; a < DIM; a++) {
        k += u32(o[a] + 1) * m;
        m *= 3u;
    }
    return k;
}

fn level_inside(lv: Level, c: ivecd) -> bool {
    return all(c >= ivecd(0)) && all(c < ivecd_of(lv.dims));
}

fn level_key(lv: Level, c: ivecd) -> u32 {
    let s = uvecd_of(lv.strides);
    var k = 0u;
    for (var a = 0u; a < DIM; a++) {
        k += u32(c[a]) * s[a];
    }
    return k;
}

fn level_cell(lv: Level, key: u32) -> ivecd {
    let s = uvecd_of(lv.strides);
    let d = ivecd_of(lv.dims);
    var c = ivecd(0);
    for (var a = 0u; a < DIM; a++) {
        c[a] = i32(key / s[a]) % d[a];
    }
    return c;
}
