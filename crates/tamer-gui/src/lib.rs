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

/// An error with its causes, `error: cause: ...`, for a screen that shows one string:
/// errors keep their causes' text out of their own message.
pub fn error_text(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}
pub use window::{BenchReport, GpuError, WindowOptions, run_window};
pub use worker::{
    Command, ManualClock, Published, SharedClock, StartRequest, Worker, WorkerConfig,
};
