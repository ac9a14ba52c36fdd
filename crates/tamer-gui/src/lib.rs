//! The tamer-lab window: winit + wgpu + egui.
//!
//! - [`worker`]: the study session, microphone and speech on threads of their own; the
//!   render loop reads their latest published state and never waits for them.
//! - [`app`]: the screens (start, consent and instructions, questionnaire forms, training
//!   with its HUD, thank-you) and the experimenter's controls, as one egui function.
//! - [`scene`]: MountainCar's hill and car and the reach arm in 3D, drawn with wgpu through
//!   an egui-wgpu paint callback.
//! - [`window`]: the winit event loop, the wgpu surface, screenshots and the frame-time
//!   benchmark.
pub mod app;
pub mod scene;
pub mod view;
pub mod window;
pub mod worker;

pub use app::{AppConfig, GuiApp};

pub use tamer_study::error_text;
pub use window::{BenchReport, GpuError, WindowOptions, run_window};
pub use worker::{
    Command, ManualClock, Published, SharedClock, StartRequest, Worker, WorkerConfig,
};
