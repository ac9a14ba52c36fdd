//! tamer-audio's integration tests: a module per area in one binary, so the crate and its
//! dependencies are linked once, not once per file.

mod fixtures;
mod fuzz_wav;
mod microphone;
mod noise_robustness;
mod push_to_talk;
mod replay;
mod wav_loading;
