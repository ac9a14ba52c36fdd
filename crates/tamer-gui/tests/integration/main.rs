//! tamer-gui's integration tests: a module per area in one binary, so the crate and its
//! dependencies are linked once, not once per file.

mod common;
mod dashboard;
mod microphone_picker;
mod replay;
mod screens;
mod silent_condition;
mod speech_hud;
