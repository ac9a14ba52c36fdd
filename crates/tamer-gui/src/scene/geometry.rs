//! What the training scene draws, as triangles: built on the CPU from the environment's
//! [`Snapshot`] each frame (a few thousand vertices), then uploaded by [`super::render`].
//!
//! Pure functions of the snapshot and the camera, so tests can check them without a GPU.

use glam::camera::rh::{proj::directx, view::look_at_mat4};
use glam::{DQuat, DVec3, Mat4, Quat, Vec2, Vec3};
use tamer_env::{PartShape, ReachSnapshot, Snapshot};

/// One vertex: world position, normal (zero for unlit, flat-coloured geometry) and colour
/// (linear RGBA).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// World position.
    pub position: [f32; 3],
    /// Unit normal for lighting; `[0, 0, 0]` draws the colour as is.
    pub normal: [f32; 3],
    /// Linear RGBA.
    pub color: [f32; 4],
}

/// Everything one frame of the scene needs: the triangles, the camera and the background.
#[derive(Clone, Debug, Default)]
pub struct SceneFrame {
    /// Vertices of all triangles.
    pub vertices: Vec<Vertex>,
    /// Triangle list indices into `vertices`.
    pub indices: Vec<u32>,
    /// World to clip space.
    pub view_proj: Mat4,
    /// Unit direction towards the light, world space.
    pub light_dir: Vec3,
    /// Background colour (linear RGBA).
    pub background: [f32; 4],
}

impl SceneFrame {
    fn push(&mut self, vertices: &[Vertex], indices: &[u32]) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(vertices);
        self.indices.extend(indices.iter().map(|i| i + base));
    }

    /// A flat, unlit triangle in the z = `z` plane (2D scenes).
    fn tri2(&mut self, a: Vec2, b: Vec2, c: Vec2, z: f32, color: [f32; 4]) {
        let v = |p: Vec2| Vertex {
            position: [p.x, p.y, z],
            normal: [0.0; 3],
            color,
        };
        self.push(&[v(a), v(b), v(c)], &[0, 1, 2]);
    }

    /// A flat quad (two triangles) from four corners in order.
    fn quad2(&mut self, corners: [Vec2; 4], z: f32, color: [f32; 4]) {
        self.tri2(corners[0], corners[1], corners[2], z, color);
        self.tri2(corners[0], corners[2], corners[3], z, color);
    }

    /// A filled disc as a fan.
    fn disc2(&mut self, centre: Vec2, radius: f32, z: f32, color: [f32; 4]) {
        const SEGMENTS: usize = 24;
        for i in 0..SEGMENTS {
            let a0 = i as f32 / SEGMENTS as f32 * std::f32::consts::TAU;
            let a1 = (i + 1) as f32 / SEGMENTS as f32 * std::f32::consts::TAU;
            self.tri2(
                centre,
                centre + radius * Vec2::new(a0.cos(), a0.sin()),
                centre + radius * Vec2::new(a1.cos(), a1.sin()),
                z,
                color,
            );
        }
    }

    /// A thick polyline (each segment a quad), e.g. the hill's outline.
    fn polyline2(&mut self, points: &[Vec2], width: f32, z: f32, color: [f32; 4]) {
        for w in points.windows(2) {
            let d = (w[1] - w[0]).normalize_or_zero();
            let n = Vec2::new(-d.y, d.x) * (width / 2.0);
            self.quad2([w[0] - n, w[1] - n, w[1] + n, w[0] + n], z, color);
        }
    }
}

/// Converts an sRGB colour byte triple to linear RGBA (the shader lights in linear space).
pub fn srgb(r: u8, g: u8, b: u8) -> [f32; 4] {
    let f = |c: u8| {
        let c = f32::from(c) / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    [f(r), f(g), f(b), 1.0]
}

/// The hill's height at `x`, as Gymnasium draws MountainCar: `sin(3x) * 0.45 + 0.55`.
pub fn hill_height(x: f64) -> f64 {
    (3.0 * x).sin() * 0.45 + 0.55
}

/// The hill's slope angle at `x` (radians): `atan(d/dx hill_height) = atan(1.35 cos 3x)`;
/// Gymnasium rotates the car by `cos(3x)` radians, a rougher approximation of the same tilt.
pub fn hill_angle(x: f64) -> f64 {
    (1.35 * (3.0 * x).cos()).atan()
}

/// Colours of the MountainCar scene (sRGB), exposed so the screenshot test can look for them.
pub mod mountain_car_colors {
    /// The sky.
    pub const SKY: [u8; 3] = [232, 240, 250];
    /// The ground under the hill curve.
    pub const HILL: [u8; 3] = [112, 170, 92];
    /// The hill's outline.
    pub const HILL_LINE: [u8; 3] = [50, 90, 40];
    /// The car's body.
    pub const CAR: [u8; 3] = [204, 51, 51];
    /// The wheels.
    pub const WHEEL: [u8; 3] = [40, 40, 40];
    /// The flag.
    pub const FLAG: [u8; 3] = [240, 200, 30];
}

/// The MountainCar scene's world rectangle (x from `min` to `max`, y from -0.05 to 1.25, room for the flag) and the
/// orthographic projection that shows it undistorted in a viewport of `aspect` = width/height.
pub fn mountain_car_projection(min: f64, max: f64, aspect: f32) -> Mat4 {
    let (x0, x1) = (min as f32, max as f32);
    let (y0, y1) = (-0.05f32, 1.25f32);
    let (w, h) = (x1 - x0, y1 - y0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    // Fit the world box inside the viewport, letterboxing the spare direction.
    let (half_w, half_h) = if w / h > aspect {
        (w / 2.0, w / 2.0 / aspect)
    } else {
        (h / 2.0 * aspect, h / 2.0)
    };
    directx::orthographic(
        cx - half_w,
        cx + half_w,
        cy - half_h,
        cy + half_h,
        -1.0,
        1.0,
    )
}

/// Car body size in world units (Gymnasium: 40 x 20 px on a 600 px wide, 1.8 unit world).
const CAR_LENGTH: f32 = 0.12;
const CAR_HEIGHT: f32 = 0.06;
const WHEEL_RADIUS: f32 = 0.022;

/// The car's pose: the point on the hill under it and its tilt.
pub fn car_pose(position: f64) -> (Vec2, f32) {
    (
        Vec2::new(position as f32, hill_height(position) as f32),
        hill_angle(position) as f32,
    )
}

/// Builds the MountainCar scene: sky, the filled hill under `y = sin(3x)*0.45+0.55`, its
/// outline, the goal flag at `goal_position` and the car tilted along the slope.
pub fn mountain_car_scene(
    position: f64,
    min_position: f64,
    max_position: f64,
    goal_position: f64,
    aspect: f32,
) -> SceneFrame {
    use mountain_car_colors as c;
    let col = |v: [u8; 3]| srgb(v[0], v[1], v[2]);
    let mut frame = SceneFrame {
        view_proj: mountain_car_projection(min_position, max_position, aspect),
        light_dir: Vec3::Z,
        background: col(c::SKY),
        ..SceneFrame::default()
    };
    const SAMPLES: usize = 120;
    let pad = 0.5;
    let (x0, x1) = (min_position - pad, max_position + pad);
    let points: Vec<Vec2> = (0..=SAMPLES)
        .map(|i| {
            let x = x0 + (x1 - x0) * i as f64 / SAMPLES as f64;
            Vec2::new(x as f32, hill_height(x) as f32)
        })
        .collect();
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        frame.quad2(
            [Vec2::new(a.x, -1.0), Vec2::new(b.x, -1.0), b, a],
            0.0,
            col(c::HILL),
        );
    }
    frame.polyline2(&points, 0.012, 0.1, col(c::HILL_LINE));

    // The flag: a pole from the hill at the goal and a pennant at its top.
    let gx = goal_position as f32;
    let gy = hill_height(goal_position) as f32;
    let pole_top = gy + 0.16;
    frame.quad2(
        [
            Vec2::new(gx - 0.004, gy),
            Vec2::new(gx + 0.004, gy),
            Vec2::new(gx + 0.004, pole_top),
            Vec2::new(gx - 0.004, pole_top),
        ],
        0.2,
        col(c::HILL_LINE),
    );
    frame.tri2(
        Vec2::new(gx + 0.004, pole_top),
        Vec2::new(gx + 0.004, pole_top - 0.05),
        Vec2::new(gx + 0.09, pole_top - 0.025),
        0.2,
        col(c::FLAG),
    );

    // The car: a body resting on two wheels, all rotated by the slope at the car.
    let (ground, angle) = car_pose(position);
    let rot = glam::Mat2::from_angle(angle);
    let local = |p: Vec2| ground + rot * p;
    let clearance = WHEEL_RADIUS * 1.2;
    let (l, h) = (CAR_LENGTH / 2.0, CAR_HEIGHT);
    frame.quad2(
        [
            local(Vec2::new(-l, clearance)),
            local(Vec2::new(l, clearance)),
            local(Vec2::new(l, clearance + h)),
            local(Vec2::new(-l, clearance + h)),
        ],
        0.3,
        col(c::CAR),
    );
    for wx in [-l * 0.6, l * 0.6] {
        frame.disc2(
            local(Vec2::new(wx, WHEEL_RADIUS)),
            WHEEL_RADIUS,
            0.4,
            col(c::WHEEL),
        );
    }
    frame
}

/// An orbit camera around a target point (z up): drag to turn, scroll to zoom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// Looked-at point, world.
    pub target: Vec3,
    /// Angle around z from the +x axis, radians.
    pub yaw: f32,
    /// Elevation above the xy plane, radians (kept within +-85 degrees).
    pub pitch: f32,
    /// Distance from the target, metres.
    pub distance: f32,
}

impl Default for OrbitCamera {
    /// Looks at the arm's workspace from the front right, slightly above.
    fn default() -> Self {
        Self {
            target: Vec3::new(0.35, 0.0, 0.2),
            yaw: -2.4,
            pitch: 0.45,
            distance: 1.6,
        }
    }
}

impl OrbitCamera {
    /// Turns the camera by a mouse drag of `delta` points.
    pub fn drag(&mut self, delta: Vec2) {
        self.yaw -= delta.x * 0.01;
        self.pitch = (self.pitch + delta.y * 0.01).clamp(-1.48, 1.48);
    }

    /// Zooms by a scroll of `delta` points (positive: closer).
    pub fn zoom(&mut self, delta: f32) {
        self.distance = (self.distance * (-delta * 0.002).exp()).clamp(0.4, 6.0);
    }

    /// The camera's position, world.
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * cy, cp * sy, sp)
    }

    /// World to clip space for a viewport of `aspect` = width/height (45 degree vertical
    /// field of view, depth 0..1 as wgpu expects).
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let view = look_at_mat4(self.eye(), self.target, Vec3::Z);
        let proj = directx::perspective(45f32.to_radians(), aspect.max(0.01), 0.02, 20.0);
        proj * view
    }
}

/// Colours of the reach scene (sRGB).
pub mod reach_colors {
    /// The floor-less background.
    pub const BACKGROUND: [u8; 3] = [200, 210, 222];
    /// The table top.
    pub const TABLE: [u8; 3] = [150, 110, 75];
    /// The fixed base and turret.
    pub const BASE: [u8; 3] = [70, 75, 85];
    /// The arm's links.
    pub const LINK: [u8; 3] = [235, 140, 40];
    /// The gripper.
    pub const GRIPPER: [u8; 3] = [60, 120, 200];
    /// The goal marker.
    pub const GOAL: [u8; 3] = [220, 40, 60];
}

fn part_color(name: &str) -> [f32; 4] {
    use reach_colors as c;
    let v = match name {
        "table" => c::TABLE,
        "base" | "turret" => c::BASE,
        n if n.starts_with("gripper") => c::GRIPPER,
        _ => c::LINK,
    };
    srgb(v[0], v[1], v[2])
}

/// Appends a box with `half` extents under the transform `(rotation, translation)`.
fn push_box(frame: &mut SceneFrame, half: Vec3, rot: Quat, pos: Vec3, color: [f32; 4]) {
    // Each face: its normal and two in-plane axes.
    let faces = [
        (Vec3::X, Vec3::Y, Vec3::Z),
        (-Vec3::X, Vec3::Z, Vec3::Y),
        (Vec3::Y, Vec3::Z, Vec3::X),
        (-Vec3::Y, Vec3::X, Vec3::Z),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (-Vec3::Z, Vec3::Y, Vec3::X),
    ];
    for (n, u, v) in faces {
        let centre = n * half;
        let (u, v) = (u * half, v * half);
        let corner = |a: f32, b: f32| Vertex {
            position: (pos + rot * (centre + a * u + b * v)).to_array(),
            normal: (rot * n).to_array(),
            color,
        };
        frame.push(
            &[
                corner(-1.0, -1.0),
                corner(1.0, -1.0),
                corner(1.0, 1.0),
                corner(-1.0, 1.0),
            ],
            &[0, 1, 2, 0, 2, 3],
        );
    }
}

/// Appends a capsule along its local z: a cylinder of `half_height` capped by hemispheres.
fn push_capsule(
    frame: &mut SceneFrame,
    radius: f32,
    half_height: f32,
    rot: Quat,
    pos: Vec3,
    color: [f32; 4],
) {
    const AROUND: usize = 16;
    const RINGS: usize = 6; // per hemisphere
    // Rings from the bottom pole to the top pole: (z offset of the ring centre, latitude).
    let mut rings: Vec<(f32, f32)> = Vec::with_capacity(2 * RINGS + 2);
    for i in 0..=RINGS {
        let lat =
            -std::f32::consts::FRAC_PI_2 + i as f32 / RINGS as f32 * std::f32::consts::FRAC_PI_2;
        rings.push((-half_height, lat));
    }
    for i in 0..=RINGS {
        let lat = i as f32 / RINGS as f32 * std::f32::consts::FRAC_PI_2;
        rings.push((half_height, lat));
    }
    let mut vertices = Vec::with_capacity(rings.len() * (AROUND + 1));
    for &(zc, lat) in &rings {
        for j in 0..=AROUND {
            let lon = j as f32 / AROUND as f32 * std::f32::consts::TAU;
            let n = Vec3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
            let p = Vec3::new(0.0, 0.0, zc) + radius * n;
            vertices.push(Vertex {
                position: (pos + rot * p).to_array(),
                normal: (rot * n).to_array(),
                color,
            });
        }
    }
    let mut indices = Vec::with_capacity((rings.len() - 1) * AROUND * 6);
    let stride = (AROUND + 1) as u32;
    for r in 0..(rings.len() as u32 - 1) {
        for j in 0..AROUND as u32 {
            let a = r * stride + j;
            let b = a + stride;
            indices.extend_from_slice(&[a, a + 1, b + 1, a, b + 1, b]);
        }
    }
    frame.push(&vertices, &indices);
}

/// Appends a sphere (a capsule of zero length).
fn push_sphere(frame: &mut SceneFrame, radius: f32, pos: Vec3, color: [f32; 4]) {
    push_capsule(frame, radius, 0.0, Quat::IDENTITY, pos, color);
}

fn quat(q: [f64; 4]) -> Quat {
    let q = DQuat::from_xyzw(q[0], q[1], q[2], q[3]).normalize();
    q.as_quat()
}

fn vec3(v: [f64; 3]) -> Vec3 {
    DVec3::from(v).as_vec3()
}

/// Builds the reach scene: the snapshot's table and arm parts as lit meshes, the goal as a
/// sphere of the success radius (with a thin post down to the table so its height reads),
/// seen by `camera` in a viewport of `aspect`.
pub fn reach_scene(snapshot: &ReachSnapshot, camera: &OrbitCamera, aspect: f32) -> SceneFrame {
    use reach_colors as c;
    let bg = c::BACKGROUND;
    let mut frame = SceneFrame {
        view_proj: camera.view_proj(aspect),
        light_dir: Vec3::new(0.4, -0.3, 0.85).normalize(),
        background: srgb(bg[0], bg[1], bg[2]),
        ..SceneFrame::default()
    };
    for part in &snapshot.parts {
        let (rot, pos, color) = (
            quat(part.rotation),
            vec3(part.translation),
            part_color(part.name),
        );
        match part.shape {
            PartShape::Box { half_extents } => {
                push_box(&mut frame, vec3(half_extents), rot, pos, color);
            }
            PartShape::Capsule {
                radius,
                half_height,
            } => push_capsule(
                &mut frame,
                radius as f32,
                half_height as f32,
                rot,
                pos,
                color,
            ),
        }
    }
    let goal = vec3(snapshot.goal);
    let g = c::GOAL;
    let goal_color = srgb(g[0], g[1], g[2]);
    push_sphere(&mut frame, snapshot.success_radius as f32, goal, goal_color);
    let post = Vec3::new(0.003, 0.003, goal.z.max(0.0) / 2.0);
    push_box(
        &mut frame,
        post,
        Quat::IDENTITY,
        Vec3::new(goal.x, goal.y, post.z),
        goal_color,
    );
    frame
}

/// The scene for any snapshot; `camera` is used by 3D scenes only.
pub fn scene_for(snapshot: &Snapshot, camera: &OrbitCamera, aspect: f32) -> SceneFrame {
    match snapshot {
        Snapshot::MountainCar {
            position,
            min_position,
            max_position,
            goal_position,
            ..
        } => mountain_car_scene(
            *position,
            *min_position,
            *max_position,
            *goal_position,
            aspect,
        ),
        Snapshot::Reach(reach) => reach_scene(reach, camera, aspect),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tamer_env::{Environment, ReachArm};

    #[test]
    fn hill_matches_gymnasium_at_hand_worked_points() {
        // x = 0: sin 0 = 0 -> 0.55. x = pi/6: sin(pi/2) = 1 -> 1.0. x = -pi/6 -> 0.10.
        assert!((hill_height(0.0) - 0.55).abs() < 1e-12);
        assert!((hill_height(std::f64::consts::PI / 6.0) - 1.0).abs() < 1e-12);
        assert!((hill_height(-std::f64::consts::PI / 6.0) - 0.10).abs() < 1e-12);
        // The valley bottom (x = -pi/6 = -0.5236) is flat; at x = 0 the slope is 1.35
        // (atan 1.35 = 0.933248 rad).
        assert!(hill_angle(-std::f64::consts::PI / 6.0).abs() < 1e-12);
        assert!((hill_angle(0.0) - 0.933_248).abs() < 1e-5);
    }

    #[test]
    fn car_sits_on_the_hill_and_the_projection_shows_the_whole_track() {
        let frame = mountain_car_scene(-0.5, -1.2, 0.6, 0.5, 16.0 / 9.0);
        assert_eq!(frame.indices.len() % 3, 0);
        let (ground, _) = car_pose(-0.5);
        assert!((ground.y - hill_height(-0.5) as f32).abs() < 1e-6);
        // Both ends of the track and the flag top project inside clip space.
        for p in [
            Vec3::new(-1.2, hill_height(-1.2) as f32, 0.0),
            Vec3::new(0.6, hill_height(0.6) as f32, 0.0),
            Vec3::new(0.5, hill_height(0.5) as f32 + 0.16, 0.0),
        ] {
            let c = frame.view_proj.project_point3(p);
            assert!(c.x.abs() <= 1.0 && c.y.abs() <= 1.0, "{p} -> {c}");
        }
    }

    #[test]
    fn reach_scene_has_every_part_and_the_camera_sees_the_gripper() {
        let env = ReachArm::default();
        let Snapshot::Reach(snap) = env.snapshot() else {
            panic!("reach snapshot")
        };
        let camera = OrbitCamera::default();
        let frame = reach_scene(&snap, &camera, 16.0 / 9.0);
        // A box is 24 vertices, a capsule (16 around, 14 rings) 14 * 17 = 238.
        let boxes = snap
            .parts
            .iter()
            .filter(|p| matches!(p.shape, PartShape::Box { .. }))
            .count();
        let capsules = snap.parts.len() - boxes;
        assert_eq!(frame.vertices.len(), boxes * 24 + capsules * 238 + 238 + 24);
        let c = frame.view_proj.project_point3(vec3(snap.gripper));
        assert!(c.x.abs() < 1.0 && c.y.abs() < 1.0 && (0.0..1.0).contains(&c.z));
    }

    #[test]
    fn orbit_camera_keeps_its_distance_and_clamps_pitch() {
        let mut cam = OrbitCamera::default();
        cam.drag(Vec2::new(120.0, 1000.0));
        assert!(cam.pitch <= 1.48);
        assert!(((cam.eye() - cam.target).length() - cam.distance).abs() < 1e-5);
    }
}
