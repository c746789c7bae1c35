// Particles as camera-facing quads read straight from the GPU particle
// arrays (no vertex buffers, no readback): flat disks in 2D, shaded sphere
// impostors with exact depth in 3D. Fluid is coloured by the chosen field
// through a 256-entry colormap; walls are drawn in grey; particles out of
// the domain are skipped.

#import particle

struct View {
    view: mat4x4<f32>,
    proj: mat4x4<f32>,
    radius: f32,
    lo: f32,
    hi: f32,
    // 0 speed, 1 pressure, 2 density, 3 kind
    field: u32,
    // 1: shaded spheres with depth (3D), 0: flat disks (2D)
    spheres: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<storage, read> cam: View;
@group(0) @binding(1) var<storage, read> lut: array<vec4<f32>, 256>;
@group(0) @binding(2) var<storage, read> pos_hi: array<vecd>;
@group(0) @binding(3) var<storage, read> pos_lo: array<vecd>;
@group(0) @binding(4) var<storage, read> vel: array<vecd>;
@group(0) @binding(5) var<storage, read> pressure: array<f32>;
@group(0) @binding(6) var<storage, read> density: array<f32>;
@group(0) @binding(7) var<storage, read> kind: array<u32>;

const WALL_GREY: vec4<f32> = vec4<f32>(0.55, 0.55, 0.55, 1.0);

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) @interpolate(flat) colour: vec4<f32>,
    @location(2) center: vec3<f32>,
}

fn field_value(i: u32) -> f32 {
    switch cam.field {
        case 0u: { return length(vel[i]); }
        case 1u: { return pressure[i]; }
        case 2u: { return density[i]; }
        default: { return f32(kind[i] & KIND_MASK); }
    }
}

@vertex
fn vs(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> VOut {
    var out: VOut;
    let corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0));
    let uv = corners[vi];
    let k = kind[ii];
    if (k & FLAG_OUT) != 0u {
        // Outside the clip volume: no fragments.
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
        return out;
    }
    let p = vec3_of(pos_hi[ii] + pos_lo[ii]);
    let center = (cam.view * vec4<f32>(p, 1.0)).xyz;
    let corner = center + vec3<f32>(uv * cam.radius, 0.0);
    out.clip = cam.proj * vec4<f32>(corner, 1.0);
    out.uv = uv;
    out.center = center;
    if (k & KIND_MASK) == KIND_FLUID || cam.field == 3u {
        let t = clamp((field_value(ii) - cam.lo) / max(cam.hi - cam.lo, 1e-30), 0.0, 1.0);
        out.colour = lut[u32(round(t * 255.0))];
    } else {
        out.colour = WALL_GREY;
    }
    return out;
}

struct FOut {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn fs(in: VOut) -> FOut {
    let r2 = dot(in.uv, in.uv);
    if r2 > 1.0 {
        discard;
    }
    var out: FOut;
    if cam.spheres == 0u {
        out.colour = in.colour;
        out.depth = in.clip.z;
        return out;
    }
    // Sphere impostor: the surface point and its normal in view space; the
    // light comes from the camera, so a sphere's centre shows its colour.
    let n = vec3<f32>(in.uv, sqrt(1.0 - r2));
    let surface = in.center + n * cam.radius;
    let clip = cam.proj * vec4<f32>(surface, 1.0);
    out.depth = clip.z / clip.w;
    let shade = 0.25 + 0.75 * n.z;
    out.colour = vec4<f32>(in.colour.rgb * shade, 1.0);
    return out;
}
