//! `--lsl`: a session's event markers on Lab Streaming Layer (the `lsl` cargo feature).
use std::sync::Arc;

use clap::Args;
use tamer_study::MarkerSink;

/// The marker flags `gui`, `study run` and `study resume` share.
#[derive(Clone, Debug, Default, Args)]
pub struct MarkerArgs {
    /// Send the session's event markers (stages, episodes, key presses, speech onsets,
    /// feedback) to Lab Streaming Layer as the string stream "tamer-lab markers", for a
    /// lab's EEG, eye-tracking or physiology recorder. Needs a build with the `lsl` feature
    /// (TAMER_LAB_FEATURES=lsl scripts/setup.sh) and liblsl (see the README).
    #[arg(long)]
    lsl: bool,
    /// With --lsl: before the session starts, wait up to this many seconds for a recorder to
    /// connect (markers sent before one connects are not recorded by it).
    #[arg(long, value_name = "SECONDS", requires = "lsl", default_value_t = 0.0)]
    lsl_wait: f64,
    /// With --lsl: the stream's name, for two set-ups on one network (each recorder picks
    /// its own).
    #[arg(
        long,
        value_name = "NAME",
        requires = "lsl",
        default_value = "tamer-lab markers"
    )]
    lsl_stream: String,
}

impl MarkerArgs {
    /// The marker outlet the flags ask for, opened (and waited on); `None` without --lsl.
    pub fn open(&self) -> anyhow::Result<Option<Arc<dyn MarkerSink>>> {
        if !self.lsl {
            return Ok(None);
        }
        open_lsl(&self.lsl_stream, self.lsl_wait).map(Some)
    }
}

#[cfg(feature = "lsl")]
fn open_lsl(name: &str, wait: f64) -> anyhow::Result<Arc<dyn MarkerSink>> {
    use anyhow::Context;
    let markers = tamer_lsl::LslMarkers::open(name).context("--lsl: opening the marker stream")?;
    let stream = markers.describe();
    eprintln!(
        "LSL: sending markers as '{}' (source id {}) with {}",
        stream.name, stream.source_id, stream.library
    );
    if wait > 0.0 {
        eprintln!("LSL: waiting up to {wait} s for a recorder to connect");
        if markers.wait_for_consumers(std::time::Duration::from_secs_f64(wait)) {
            eprintln!("LSL: a recorder is connected");
        } else {
            eprintln!("LSL: warning: no recorder connected; starting anyway");
        }
    }
    Ok(Arc::new(markers))
}

#[cfg(not(feature = "lsl"))]
fn open_lsl(_name: &str, _wait: f64) -> anyhow::Result<Arc<dyn MarkerSink>> {
    anyhow::bail!(
        "--lsl: this tamer-lab was built without Lab Streaming Layer markers; rebuild it with \
         the `lsl` feature (TAMER_LAB_FEATURES=lsl scripts/setup.sh, or cargo build --features \
         lsl)"
    )
}
