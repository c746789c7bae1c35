//! The particle renderer against pixels computed by hand: colours at the
//! particles' projected centres, the background elsewhere, the legend, the
//! image size, occlusion in 3D, and identical bytes on a second render.
use wgsph::particles::{HostParticles, Kind, ParticleSet};
use wgsph::render::{Camera, Colormap, Frame, RenderField, Renderer};
use wgsph::Dim;

use crate::common::gpu;

fn set(dim: Dim, parts: &[([f64; 3], f32, Kind)]) -> ParticleSet {
    let mut host = HostParticles::default();
    for &(p, pressure, kind) in parts {
        host.push(p, [0.0; 3], 1000.0, 1.0, kind);
        *host.pressure.last_mut().unwrap() = pressure;
    }
    ParticleSet::upload(gpu(), dim, [-2.0; 3], &host).unwrap()
}

fn pixel(img: &wgsph::io::Image, x: usize, y: usize) -> [u8; 3] {
    let i = 3 * (y * img.width as usize + x);
    [img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]]
}

fn close(a: [u8; 3], b: [u8; 3], tol: i32) -> bool {
    (0..3).all(|k| (a[k] as i32 - b[k] as i32).abs() <= tol)
}

#[test]
fn disks_in_2d_land_where_projected_in_their_colours() {
    let s = set(
        Dim::Two,
        &[
            ([0.25, 0.5, 0.0], 0.0, Kind::Fluid),
            ([0.75, 0.5, 0.0], 1.0, Kind::Fluid),
            ([0.5, 0.2, 0.0], 0.5, Kind::Wall),
        ],
    );
    let r = Renderer::new(gpu(), Dim::Two, s.n).unwrap();
    let frame = Frame {
        width: 400,
        height: 300,
        field: RenderField::Pressure,
        colormap: Colormap::Viridis,
        range: Some([0.0, 1.0]),
        camera: Camera::Fit { lo: [0.0, 0.0], hi: [1.0, 1.0] },
        radius: 0.05,
        time: 0.5,
    };
    let img = r.render(gpu(), &s, &frame).unwrap();
    assert_eq!((img.width, img.height, img.rgb.len()), (400, 300, 400 * 300 * 3));
    // Viewport 270 x 300; the box (plus a radius) is 1.1 wide, so 1.1/0.9 tall.
    let (vw, vh, w, h) = (270.0, 300.0, 1.1, 1.1 / 0.9);
    let at = |x: f64, y: f64| (((x - 0.5) / w * vw + vw / 2.0) as usize, (vh / 2.0 - (y - 0.5) / h * vh) as usize);
    let (x, y) = at(0.25, 0.5);
    assert_eq!(pixel(&img, x, y), Colormap::Viridis.rgb8(0));
    let (x, y) = at(0.75, 0.5);
    assert_eq!(pixel(&img, x, y), Colormap::Viridis.rgb8(255));
    let (x, y) = at(0.5, 0.2);
    assert_eq!(pixel(&img, x, y), [140, 140, 140], "walls are grey");
    // Background away from particles and text; just outside a disk.
    assert_eq!(pixel(&img, 5, 295), [255, 255, 255]);
    let (x, y) = at(0.25, 0.5 + 0.07);
    assert_eq!(pixel(&img, x, y), [255, 255, 255]);
    // Colour bar: its top is the map's end, its bottom the start.
    assert!(close(pixel(&img, 400 - 130 + 30, 41), Colormap::Viridis.rgb8(255), 3));
    assert!(close(pixel(&img, 400 - 130 + 30, 259), Colormap::Viridis.rgb8(0), 3));
    let legend_ink =
        (0..300).flat_map(|y| (275..400).map(move |x| (x, y))).filter(|&(x, y)| pixel(&img, x, y) == [0, 0, 0]).count();
    assert!(legend_ink > 100, "legend text missing ({legend_ink} black pixels)");
    // Same input, same bytes.
    assert_eq!(r.render(gpu(), &s, &frame).unwrap().rgb, img.rgb);
}

#[test]
fn spheres_in_3d_hide_what_is_behind_them() {
    let front = ([1.0, 0.0, 0.0], 1.0, Kind::Fluid);
    let back = ([-1.0, 0.0, 0.0], 0.0, Kind::Fluid);
    let frame = Frame {
        width: 330,
        height: 200,
        field: RenderField::Pressure,
        colormap: Colormap::Magma,
        range: Some([0.0, 1.0]),
        camera: Camera::Perspective { position: [6.0, 0.0, 0.0], target: [0.0, 0.0, 0.0], fov_deg: 40.0 },
        radius: 0.4,
        time: 0.0,
    };
    for order in [[front, back], [back, front]] {
        let s = set(Dim::Three, &order);
        let r = Renderer::new(gpu(), Dim::Three, s.n).unwrap();
        let img = r.render(gpu(), &s, &frame).unwrap();
        // Centre of the 200 x 200 viewport: the front sphere, lit head-on.
        assert!(close(pixel(&img, 100, 100), Colormap::Magma.rgb8(255), 2), "{:?}", pixel(&img, 100, 100));
    }
    // Alone, the back sphere shows its own colour there.
    let s = set(Dim::Three, &[back]);
    let img = Renderer::new(gpu(), Dim::Three, 1).unwrap().render(gpu(), &s, &frame).unwrap();
    assert!(close(pixel(&img, 100, 100), Colormap::Magma.rgb8(0), 2));
    assert_eq!(pixel(&img, 5, 195), [255, 255, 255]);
}
