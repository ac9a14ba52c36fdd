//! The tamer-lab window: winit + wgpu + egui.
//!
//! - [`worker`]: the study session, microphone and speech on threads of their own; the
//!   render loop reads their latest published state and never waits for them.
//! - [`app`]: picks the screen the published state calls for and sends on what it returns.
//! - [`screens`]: one file per screen (start, consent and text, questionnaire, training,
//!   the experimenter's bar and dashboard, the replay viewer), each a `ui` function.
//! - [`recording`]: a session log opened read-only, and the scene at any time in it.
//! - [`settings`]: what the window remembers on this machine (the picked microphone).
//! - [`stats`]: the dashboard's figures, folded from the session log.
//! - [`scene`]: MountainCar's hill and car and the reach arm in 3D, drawn with wgpu through
//!   an egui-wgpu paint callback.
//! - [`window`]: the winit event loop, the wgpu surface, screenshots and the frame-time
//!   benchmark.
pub mod app;
pub mod recording;
pub mod scene;
pub mod screens;
pub mod settings;
pub mod stats;
pub mod view;
pub mod window;
pub mod worker;

pub use app::{AppConfig, GuiApp};

pub use settings::MachineSettings;
pub use tamer_study::error_text;
pub use window::{BenchReport, GpuError, ReplayOptions, WindowOptions, run_window};
pub use worker::{
    Command, ManualClock, Published, SharedClock, StartRequest, Worker, WorkerConfig,
};
