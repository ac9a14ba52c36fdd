//! tamer-env's integration tests: a module per area in one binary, so the crate and its
//! dependencies are linked once, not once per file.

mod gymnasium_mountain_car;
mod reach;
