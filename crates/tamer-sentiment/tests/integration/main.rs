//! tamer-sentiment's integration tests: a module per area in one binary, so the crate and its
//! dependencies are linked once, not once per file.

mod distilbert_tiny;
mod language;
