//! The end-to-end tests: the `tamer-lab` command, its window and the library crates
//! together. One binary with a module per area, not one binary per file: each binary
//! links the whole dependency tree (candle, whisper.cpp, wgpu), and one per file
//! filled CI's disk.

mod analyze;
mod diagnostics_log;
mod env_cli;
mod gui_replay;
mod gui_window;
mod live_microphone;
mod lsl_markers;
mod replication;
mod sentiment;
mod simulate;
mod slurm;
mod speech;
mod study_cli_errors;
mod study_common;
mod study_crash;
mod study_export;
mod study_faults;
mod study_plan;
mod study_recordings;
mod study_session;
mod xvfb;
