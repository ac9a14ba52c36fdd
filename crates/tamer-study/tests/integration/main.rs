//! tamer-study's integration tests: a module per area in one binary, so the crate and its
//! dependencies are linked once, not once per file.

mod advice;
mod codebook;
mod common;
mod fuzz_log;
mod fuzz_protocol;
mod fuzz_script;
mod headless;
mod protocols;
mod reaction_delay;
mod session;
mod simulation_equivalence;
