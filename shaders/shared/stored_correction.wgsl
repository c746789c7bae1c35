// B_i^-1 (`correction.wgsl`) kept per particle between the VMS passes:
// 9 floats, column-major. The including kernel binds `corr`.

fn load_correction(i: u32) -> mat3x3<f32> {
    var m: mat3x3<f32>;
    for (var k = 0u; k < 9u; k++) {
        m[k / 3u][k % 3u] = corr[i * 9u + k];
    }
    return m;
}
