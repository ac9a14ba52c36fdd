//! Diagnostics through `tracing`, written to one log file per session.
//!
//! The study's record is the session log (`session.jsonl`); this file beside it
//! ([`LOG_FILE`]) holds the program's diagnostics for that session: what tamer-lab reports with
//! `tracing`, and the messages of the libraries under it that used to be lost: wgpu's and
//! winit's (through the `log` crate, bridged here) and whisper.cpp's and ggml's (tamer-speech
//! forwards them). When something odd happens in a lab (a black scene, a slow transcription),
//! the file shows what the graphics driver and the speech model said at the time.
//!
//! [`init`] installs the subscriber once per program. [`attach_session_log`] points it at a
//! session's folder until the returned guard is dropped. What is logged before any session
//! (the graphics adapter, the Whisper model loading) is kept in memory and written at the top
//! of each session's file, since that is when those libraries speak. `TAMER_LAB_LOG` (an
//! `EnvFilter` such as `info` or `wgpu_core=debug`) also echoes messages to stderr.
//!
//! Writing diagnostics never stops a session: a full disk or an unwritable file loses only
//! diagnostics, never a study record.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer, fmt};

/// The diagnostics file in each participant's folder, beside `session.jsonl`.
pub const LOG_FILE: &str = "tamer-lab.log";

/// Set to an `EnvFilter` (e.g. `info`) to see messages on stderr as well.
pub const ENV_VAR: &str = "TAMER_LAB_LOG";

/// What goes into the file: tamer-lab's and whisper.cpp's information, and only warnings from
/// the graphics stack, whose information level logs every frame's resources.
const FILE_FILTER: &str = "info,wgpu_core=warn,wgpu_hal=warn,naga=warn,winit=warn";

/// The most start-up text kept for the top of each session's file.
const STARTUP_KEEP_BYTES: usize = 64 * 1024;

/// Where messages go now.
struct Sink {
    /// The attached session's file, with its guard's id.
    session: Option<(u64, File)>,
    /// What was logged before the first session, for the top of each session's file.
    startup: Vec<u8>,
    /// Whether a session has been attached (after that, messages between sessions are not
    /// start-up any more and are dropped).
    any_session: bool,
}

static SINK: Mutex<Sink> = Mutex::new(Sink {
    session: None,
    startup: Vec::new(),
    any_session: false,
});
static NEXT_GUARD: AtomicU64 = AtomicU64::new(1);

fn sink() -> std::sync::MutexGuard<'static, Sink> {
    SINK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The writer the file layer formats into: the attached session's file, or the start-up
/// buffer.
struct SessionWriter;

impl Write for SessionWriter {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let sink = &mut *sink();
        match &mut sink.session {
            // A failed write loses this diagnostic line only.
            Some((_, file)) => drop(file.write_all(buf)),
            None if !sink.any_session && sink.startup.len() + buf.len() <= STARTUP_KEEP_BYTES => {
                sink.startup.extend_from_slice(buf);
            }
            None => {}
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// Installs the subscriber for this program (the `log` crate bridged into it); call once at
/// start. Fails only if another subscriber is already installed, or `TAMER_LAB_LOG` is not a
/// valid filter.
pub fn init() -> Result<(), String> {
    let file = fmt::layer()
        .with_writer(|| SessionWriter)
        .with_ansi(false)
        .with_filter(EnvFilter::new(FILE_FILTER));
    let stderr = match std::env::var(ENV_VAR) {
        Ok(filter) if !filter.is_empty() => Some(fmt::layer().with_writer(io::stderr).with_filter(
            EnvFilter::try_new(&filter).map_err(|e| {
                format!("{ENV_VAR}={filter} is not a log filter ({e}); try {ENV_VAR}=info")
            })?,
        )),
        _ => None,
    };
    tracing_subscriber::registry()
        .with(file)
        .with(stderr)
        .try_init()
        .map_err(|e| format!("installing the diagnostics log: {e}"))
}

/// While alive, diagnostics go to a session's [`LOG_FILE`]; dropping it detaches the file.
#[derive(Debug)]
pub struct SessionLogGuard {
    id: u64,
    path: PathBuf,
}

impl SessionLogGuard {
    /// The file diagnostics go to.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for SessionLogGuard {
    fn drop(&mut self) {
        let mut sink = sink();
        if sink.session.as_ref().is_some_and(|(id, _)| *id == self.id) {
            sink.session = None;
        }
    }
}

/// Sends diagnostics to `dir`'s [`LOG_FILE`] (appending, so a resumed session continues its
/// file), starting with what the program logged before its first session. The newest
/// attached session wins if two overlap (one process runs one session at a time).
pub fn attach_session_log(dir: &Path) -> io::Result<SessionLogGuard> {
    let path = dir.join(LOG_FILE);
    let mut file = File::options().create(true).append(true).open(&path)?;
    let mut sink = sink();
    if !sink.startup.is_empty() {
        file.write_all(b"--- logged at program start, before this session ---\n")?;
        file.write_all(&sink.startup)?;
        file.write_all(b"--- session ---\n")?;
    }
    let id = NEXT_GUARD.fetch_add(1, Ordering::Relaxed);
    sink.session = Some((id, file));
    sink.any_session = true;
    Ok(SessionLogGuard { id, path })
}
