//! The real window under Xvfb with Mesa's lavapipe: `tamer-lab gui` runs a few seconds of
//! the demo session (auto-advancing through consent and the practice instructions), saves a
//! screenshot of its own surface, and the test checks the scene was drawn: the sky, the hill
//! and the car in their colours, and the car sitting on the hill curve where the projection
//! puts it, with its edges smoothed.
//!
//! Needs `xvfb-run` and Mesa's Vulkan driver (scripts/setup.sh installs both).

use crate::xvfb;
use std::path::Path;
use tamer_gui::scene::geometry::{hill_height, mountain_car_colors as c, mountain_car_projection};

fn close(p: &image::Rgba<u8>, want: [u8; 3], tol: i32) -> bool {
    (0..3).all(|i| (i32::from(p[i]) - i32::from(want[i])).abs() <= tol)
}

#[test]
fn demo_session_draws_the_hill_and_the_car_under_xvfb() {
    let _window = xvfb::one_window_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("window.png");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    xvfb::run_ok(
        xvfb::tamer_lab("1600x900")
            .args([
                "gui",
                "--participant",
                "P01",
                "--auto-advance",
                "--no-microphone",
                "--no-speech",
                "--run-seconds",
                "6",
            ])
            .arg("--data-dir")
            .arg(dir.path().join("data"))
            .arg("--screenshot")
            .arg(&shot)
            .current_dir(root),
    );
    // The graphics stack's messages (which adapter drew the window) are in the session's
    // diagnostics file, not lost.
    let diagnostics = dir.path().join("data/demo/P01/tamer-lab.log");
    let diagnostics = std::fs::read_to_string(&diagnostics).expect("the diagnostics file");
    assert!(
        diagnostics
            .lines()
            .any(|l| l.contains("egui_wgpu") && l.contains("adapter")),
        "wgpu's adapter report: {diagnostics}"
    );
    let img = image::open(&shot).expect("screenshot written").to_rgba8();
    assert_eq!((img.width(), img.height()), (1280, 720), "window size");

    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    let (mut hill, mut car_x, mut car_y, mut car_n) = (0u64, 0f64, 0f64, 0u64);
    for (x, y, p) in img.enumerate_pixels() {
        // The scene's rectangle is where sky or ground is.
        if close(p, c::SKY, 3) || close(p, c::HILL, 3) {
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
        if close(p, c::HILL, 3) {
            hill += 1;
        }
        if close(p, c::CAR, 3) {
            car_x += f64::from(x);
            car_y += f64::from(y);
            car_n += 1;
        }
    }
    assert!(
        x1 > x0 + 400 && y1 > y0 + 300,
        "a large sky area: {x0},{y0}-{x1},{y1}"
    );
    assert!(hill > 50_000, "the hill is drawn: {hill} pixels");
    assert!(car_n > 300, "the car is drawn: {car_n} pixels");

    // World <-> pixel through the renderer's own projection of the demo's track.
    let (w, h) = (f64::from(x1 - x0 + 1), f64::from(y1 - y0 + 1));
    let proj = mountain_car_projection(-1.2, 0.6, (w / h) as f32);
    let to_px = |x: f64, y: f64| {
        let n = proj.project_point3(glam::Vec3::new(x as f32, y as f32, 0.0));
        (
            f64::from(x0) + (f64::from(n.x) + 1.0) / 2.0 * w,
            f64::from(y0) + (1.0 - f64::from(n.y)) / 2.0 * h,
        )
    };
    // Under the valley floor is hill; high above the left slope is sky.
    let (vx, vy) = to_px(-std::f64::consts::FRAC_PI_6, 0.02);
    assert!(
        close(img.get_pixel(vx as u32, vy as u32), c::HILL, 3),
        "hill at the valley"
    );
    let (sx, sy) = to_px(-1.0, 1.1);
    assert!(
        close(img.get_pixel(sx as u32, sy as u32), c::SKY, 3),
        "sky above the slope"
    );
    // The car's centre is on the curve: invert the projection for its x, then its y must
    // be the hill's height plus the body's lift (wheels and half the body, ~0.06 units).
    let (cx, cy) = (car_x / car_n as f64, car_y / car_n as f64);
    let inv = proj.inverse();
    let nx = (cx - f64::from(x0)) / w * 2.0 - 1.0;
    let ny = 1.0 - (cy - f64::from(y0)) / h * 2.0;
    let world = inv.project_point3(glam::Vec3::new(nx as f32, ny as f32, 0.0));
    let lift = f64::from(world.y) - hill_height(f64::from(world.x));
    assert!(
        (-1.2..=0.6).contains(&f64::from(world.x)) && (0.0..0.12).contains(&lift),
        "car centre at world ({}, {}) is {lift} above the hill",
        world.x,
        world.y
    );

    // The edges are smoothed: lavapipe draws the scene at half resolution, and the blit
    // scales it up bilinearly, so where the outline meets the sky there are blended
    // pixels, in no colour of the palette. The progress line's text over the scene and the
    // rasteriser's own edges give about 5,000 such pixels with a nearest-texel copy; the
    // bilinear one gives about 12,500.
    let palette = [c::SKY, c::HILL, c::HILL_LINE, c::CAR, c::WHEEL, c::FLAG];
    let blended = (y0..=y1)
        .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let p = img.get_pixel(x, y);
            !palette.iter().any(|&want| close(p, want, 3))
        })
        .count();
    assert!(blended > 8000, "{blended} blended edge pixels");
}
