//! The replay viewer and the dashboard in a real window under Xvfb with Mesa's lavapipe:
//! a short headless session is recorded, `tamer-lab replay --at T` saves a screenshot, and
//! the car in it sits where the log puts it at T; `tamer-lab gui --dashboard` draws the
//! dashboard beside the scene. A log that is not there is refused naming it.
//!
//! Needs `xvfb-run` and Mesa's Vulkan driver (scripts/setup.sh installs both).

use crate::xvfb;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tamer_gui::scene::geometry::{mountain_car_colors as c, mountain_car_projection};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn close(p: &image::Rgba<u8>, want: [u8; 3], tol: i32) -> bool {
    (0..3).all(|i| (i32::from(p[i]) - i32::from(want[i])).abs() <= tol)
}

fn under_xvfb(args: &[&str]) -> Output {
    let _window = xvfb::one_window_at_a_time();
    xvfb::run_ok(xvfb::tamer_lab("1600x900").args(args).current_dir(ROOT))
}

/// The demo's key condition alone for 12 s, no practice and no forms, run headless with
/// three key presses; returns the log.
fn recorded_session(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(format!("{ROOT}/study_protocols/demo.json")).unwrap();
    let mut p: serde_json::Value = serde_json::from_str(&text).unwrap();
    p["conditions"] = serde_json::json!([{"condition": "deep-tamer"}]);
    p["practice"]["iterations"] = 0.into();
    p["training"] = serde_json::json!({"minutes": 0.2});
    p["evaluation"]["runs"] = 1.into();
    p["questionnaires"] = serde_json::json!({
        "dir": format!("{ROOT}/study_protocols/questionnaires"),
        "pre": [], "post_condition": [],
    });
    let protocol = dir.join("short.json");
    std::fs::write(&protocol, p.to_string()).unwrap();
    let script = dir.join("script.json");
    std::fs::write(
        &script,
        serde_json::json!({"blocks": {"default": {"events": [
            {"at": 2.0, "key": "ArrowUp"}, {"at": 4.0, "key": "PageDown"},
            {"at": 6.5, "key": "ArrowUp"}]}}})
        .to_string(),
    )
    .unwrap();
    let data = dir.join("data");
    let output = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(["study", "run", "--headless", "--participant", "P01"])
        .arg("--protocol")
        .arg(&protocol)
        .arg("--script")
        .arg(&script)
        .arg("--data-dir")
        .arg(&data)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    data.join("demo/P01/session.jsonl")
}

/// The bounding box of the scene (sky or hill pixels) and the car's centre, in pixels.
fn scene_and_car(img: &image::RgbaImage) -> ([u32; 4], (f64, f64)) {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    let (mut cx, mut cy, mut n) = (0.0, 0.0, 0u64);
    for (x, y, p) in img.enumerate_pixels() {
        if close(p, c::SKY, 3) || close(p, c::HILL, 3) {
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
        if close(p, c::CAR, 3) {
            cx += f64::from(x);
            cy += f64::from(y);
            n += 1;
        }
    }
    assert!(n > 100, "the car is drawn: {n} pixels");
    ([x0, y0, x1, y1], (cx / n as f64, cy / n as f64))
}

#[test]
fn replay_window_shows_the_car_where_the_log_has_it() {
    let dir = tempfile::tempdir().unwrap();
    let log = recorded_session(dir.path());
    let before = std::fs::read(&log).unwrap();
    let records = tamer_study::read_log(&log).unwrap().records;
    let start = records[0].time;
    // 8.35 s into the session: the scene then shows the state the next step was chosen in.
    let at = 8.35;
    let position = records
        .iter()
        .find_map(|r| match &r.event {
            tamer_study::Event::EnvStep { observation, .. } if r.time > start + at => {
                Some(observation[0])
            }
            _ => None,
        })
        .expect("a step after the time shown");
    let shot = dir.path().join("replay.png");
    under_xvfb(&[
        "replay",
        log.to_str().unwrap(),
        "--at",
        &at.to_string(),
        "--no-dashboard",
        "--run-seconds",
        "3",
        "--screenshot",
        shot.to_str().unwrap(),
    ]);
    let img = image::open(&shot).expect("screenshot written").to_rgba8();
    assert_eq!((img.width(), img.height()), (1280, 720), "window size");
    let ([x0, y0, x1, y1], (cx, cy)) = scene_and_car(&img);
    assert!(
        x1 > x0 + 400 && y1 > y0 + 300,
        "a large scene: {x0},{y0}-{x1},{y1}"
    );
    // The car's centre, back through the renderer's projection, is at the logged position.
    let (w, h) = (f64::from(x1 - x0 + 1), f64::from(y1 - y0 + 1));
    let proj = mountain_car_projection(-1.2, 0.6, (w / h) as f32);
    let nx = (cx - f64::from(x0)) / w * 2.0 - 1.0;
    let ny = 1.0 - (cy - f64::from(y0)) / h * 2.0;
    let world = proj
        .inverse()
        .project_point3(glam::Vec3::new(nx as f32, ny as f32, 0.0));
    assert!(
        (f64::from(world.x) - position).abs() < 0.05,
        "car at x = {} in the picture, {position} in the log",
        world.x
    );
    // The timeline below the scene: its black cursor line crosses the bar.
    let timeline_dark = (y1 + 1..img.height())
        .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| close(img.get_pixel(x, y), [0, 0, 0], 10))
        .count();
    assert!(
        timeline_dark > 50,
        "the timeline's cursor: {timeline_dark} pixels"
    );
    assert_eq!(std::fs::read(&log).unwrap(), before, "replay wrote nothing");
}

#[test]
fn dashboard_sits_beside_the_scene_with_its_text() {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("dashboard.png");
    under_xvfb(&[
        "gui",
        "--participant",
        "P01",
        "--auto-advance",
        "--training-only",
        "--dashboard",
        "--no-microphone",
        "--no-speech",
        "--data-dir",
        dir.path().join("data").to_str().unwrap(),
        "--run-seconds",
        "6",
        "--screenshot",
        shot.to_str().unwrap(),
    ]);
    let img = image::open(&shot).expect("screenshot written").to_rgba8();
    let ([x0, _, x1, _], _) = scene_and_car(&img);
    // The dashboard's 440 points on the left, the HUD's 330 on the right.
    assert!((440..=446).contains(&x0), "scene starts at x = {x0}");
    assert!((948..=952).contains(&x1), "scene ends at x = {x1}");
    // Its text: light pixels on the dark panel (which has none of its own), in its upper
    // and lower halves; each half holds several lines of figures, about 150-200 each.
    let light = |ys: std::ops::Range<u32>| {
        ys.flat_map(|y| (0..x0).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(x, y)[0] > 100)
            .count()
    };
    let (upper, lower) = (light(30..360), light(360..720));
    assert!(
        upper > 1000,
        "learning and feedback figures: {upper} light pixels"
    );
    assert!(
        lower > 1000,
        "microphone and halts figures: {lower} light pixels"
    );
}

#[test]
fn replay_of_a_missing_log_names_it_and_the_fix() {
    let output = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(["replay", "no/such/P07/session.jsonl"])
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("no/such/P07/session.jsonl: no session log there")
            && stderr.contains("pass a session.jsonl"),
        "{stderr}"
    );
}
