//! whisper.cpp's log, captured instead of sprayed on stderr, and shown when something fails.
//!
//! whisper-rs reports a failed load only as `InitError`; the reason (a wrong tensor size, a
//! truncated file) is in whisper.cpp's log. Loading prints some 30 lines of it, which would bury
//! `tamer-lab listen`'s output, so the lines are kept here and attached to the error instead.
//! Set `TAMER_LAB_WHISPER_LOG=1` to see them live as well. Every complete line also goes to
//! `tracing` (target `whisper.cpp`), so a session's diagnostics file (tamer-logging) keeps it.
use std::ffi::{CStr, c_char, c_void};
use std::sync::{Mutex, Once, OnceLock};

/// Environment variable that also echoes whisper.cpp's log to stderr as it is written.
pub const ECHO_ENV_VAR: &str = "TAMER_LAB_WHISPER_LOG";

/// The most log text kept (whisper.cpp writes about 3 KB per model load).
const KEEP_BYTES: usize = 64 * 1024;

static LOG: Mutex<String> = Mutex::new(String::new());
/// The line being written (whisper.cpp writes some lines in pieces), and its level.
static LINE: Mutex<(String, u32)> = Mutex::new((String::new(), 0));
static INSTALL: Once = Once::new();
static ECHO: OnceLock<bool> = OnceLock::new();

use whisper_rs::whisper_rs_sys::{
    ggml_log_level_GGML_LOG_LEVEL_CONT as GGML_LOG_LEVEL_CONT,
    ggml_log_level_GGML_LOG_LEVEL_ERROR as GGML_LOG_LEVEL_ERROR,
    ggml_log_level_GGML_LOG_LEVEL_WARN as GGML_LOG_LEVEL_WARN,
};

/// Hands each complete line to `tracing` at its level (a continuation piece keeps the level
/// of its line).
fn trace_lines(level: u32, text: &str) {
    let mut line = LINE.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if line.0.is_empty() || level != GGML_LOG_LEVEL_CONT {
        line.1 = level;
    }
    line.0.push_str(text);
    while let Some(end) = line.0.find('\n') {
        let complete: String = line.0.drain(..=end).collect();
        let complete = complete.trim_end();
        if complete.is_empty() {
            continue;
        }
        match line.1 {
            GGML_LOG_LEVEL_ERROR => tracing::error!(target: "whisper.cpp", "{complete}"),
            GGML_LOG_LEVEL_WARN => tracing::warn!(target: "whisper.cpp", "{complete}"),
            _ => tracing::info!(target: "whisper.cpp", "{complete}"),
        }
    }
}

unsafe extern "C" fn capture(level: u32, text: *const c_char, _user_data: *mut c_void) {
    if text.is_null() {
        return;
    }
    // SAFETY: whisper.cpp and ggml pass a NUL-terminated string valid for this call.
    let text = unsafe { CStr::from_ptr(text) }.to_string_lossy();
    if *ECHO.get_or_init(|| std::env::var_os(ECHO_ENV_VAR).is_some_and(|v| v != "0")) {
        eprint!("{text}");
    }
    trace_lines(level, &text);
    let mut log = LOG.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    log.push_str(&text);
    if log.len() > KEEP_BYTES {
        let cut = log.len() - KEEP_BYTES / 2;
        let cut = (cut..log.len())
            .find(|&i| log.is_char_boundary(i))
            .unwrap_or(0);
        log.drain(..cut);
    }
}

/// Routes whisper.cpp's and ggml's log into the capture buffer (once per process).
pub fn install() {
    INSTALL.call_once(|| {
        // SAFETY: `capture` matches ggml_log_callback and lives for the whole program.
        unsafe { whisper_rs::whisper_rs_sys::whisper_log_set(Some(capture), std::ptr::null_mut()) };
    });
}

/// Empties the buffer, so the next [`take`] returns only what follows.
pub fn clear() {
    LOG.lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .clear();
}

/// Takes the captured log, without blank lines, for an error message.
pub fn take() -> String {
    let log = std::mem::take(&mut *LOG.lock().unwrap_or_else(|p| p.into_inner()));
    log.lines()
        .map(str::trim_end)
        .filter(|line| !line.is_empty())
        .collect::<Vec<_>>()
        .join("\n")
}
