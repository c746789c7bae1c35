// Flat indices over a 2D grid of workgroups: dispatches of more than 65535
// workgroups are split into rows (see `gpu::dispatch_size`). `WG` is the
// workgroup size the Rust kernel type put in the preamble.

fn flat_group(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.y * nwg.x + wid.x;
}

fn flat_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return flat_group(wid, nwg) * WG + lid;
}
