//! The training scene: geometry from the environment's snapshot ([`geometry`]) drawn with
//! wgpu inside egui through a paint callback ([`render`]).
pub mod geometry;
pub mod render;

pub use geometry::{OrbitCamera, SceneFrame, Vertex, scene_for};
pub use render::{SceneCallback, SceneTarget};
