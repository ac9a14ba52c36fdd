//! The study's event markers on Lab Streaming Layer (LSL), for labs that record EEG, eye
//! tracking or physiology beside a session: their recorder (LabRecorder, or any LSL inlet)
//! stores the markers on the same clock as the other streams.
//!
//! liblsl is loaded when a session asks for markers, not linked: a lab already has it (its
//! LSL apps, or `pip install pylsl`, which ships it), and the Rust `lsl` crate builds a
//! liblsl whose bundled Boost no longer compiles against current glibc. The few C functions
//! a marker outlet needs are declared here, as liblsl's `lsl_c.h` has them.
//!
//! [`LslMarkers`] is one string-marker outlet (`type` "Markers", irregular rate, one
//! channel), implementing [`MarkerSink`]: the session decides what is a marker and when it
//! happened (`tamer_study::markers`).

use std::ffi::{CStr, CString, c_char, c_double, c_void};
use std::path::{Path, PathBuf};
use std::time::Duration;

use tamer_study::{MarkerSink, MarkerStream};

/// Names the user sets to choose a liblsl: ours first, then pylsl's own.
pub const LIBRARY_ENV_VARS: [&str; 2] = ["TAMER_LAB_LIBLSL", "PYLSL_LIB"];

/// liblsl could not be loaded or refused to open the outlet.
#[derive(Debug, thiserror::Error)]
pub enum LslError {
    /// No liblsl was found, or it lacks a function a marker outlet needs.
    #[error(
        "no usable liblsl (tried {tried}). Install it with `python3 -m pip install --target \
         ~/.cache/tamer-lab/lsl pylsl==1.18.6` (TAMER_LAB_FEATURES=lsl scripts/setup.sh does \
         this), or point TAMER_LAB_LIBLSL at your lab's liblsl.so"
    )]
    NotFound {
        /// Each place tried, with why it failed.
        tried: String,
    },
    /// liblsl returned no outlet.
    #[error("liblsl ({library}) could not create the marker outlet '{name}'")]
    Outlet {
        /// The library.
        library: String,
        /// The stream name.
        name: String,
    },
    /// A name with a NUL byte in it.
    #[error("the LSL stream name or source id {0:?} contains a NUL byte")]
    Name(String),
}

type LocalClock = unsafe extern "C" fn() -> c_double;
type LibraryVersion = unsafe extern "C" fn() -> i32;
type CreateStreaminfo = unsafe extern "C" fn(
    *const c_char,
    *const c_char,
    i32,
    c_double,
    i32,
    *const c_char,
) -> *mut c_void;
type DestroyStreaminfo = unsafe extern "C" fn(*mut c_void);
type CreateOutlet = unsafe extern "C" fn(*mut c_void, i32, i32) -> *mut c_void;
type DestroyOutlet = unsafe extern "C" fn(*mut c_void);
type PushSampleStrtp =
    unsafe extern "C" fn(*mut c_void, *const *const c_char, c_double, i32) -> i32;
type WaitForConsumers = unsafe extern "C" fn(*mut c_void, c_double) -> i32;
type HaveConsumers = unsafe extern "C" fn(*mut c_void) -> i32;

/// `lsl_channel_format_t`'s `cft_string`.
const CHANNEL_FORMAT_STRING: i32 = 3;
/// `LSL_IRREGULAR_RATE`: markers come when things happen.
const IRREGULAR_RATE: c_double = 0.0;
/// Buffered per inlet, in hundreds of samples for an irregular stream (liblsl's default, 360,
/// is 36,000 markers: hours of a session).
const MAX_BUFFERED: i32 = 360;

/// A loaded liblsl and the functions a marker outlet calls.
struct Liblsl {
    path: PathBuf,
    version: i32,
    local_clock: LocalClock,
    create_streaminfo: CreateStreaminfo,
    destroy_streaminfo: DestroyStreaminfo,
    create_outlet: CreateOutlet,
    destroy_outlet: DestroyOutlet,
    push_sample_strtp: PushSampleStrtp,
    wait_for_consumers: WaitForConsumers,
    have_consumers: HaveConsumers,
    /// Kept last so the function pointers above never outlive it.
    _library: libloading::Library,
}

impl Liblsl {
    /// Loads the first liblsl that has every function, in [`candidates`]' order.
    fn load() -> Result<Self, LslError> {
        let mut tried = Vec::new();
        for candidate in candidates() {
            match Self::open(&candidate) {
                Ok(lib) => return Ok(lib),
                Err(why) => tried.push(format!("{}: {why}", candidate.display())),
            }
        }
        Err(LslError::NotFound {
            tried: tried.join("; "),
        })
    }

    fn open(path: &Path) -> Result<Self, libloading::Error> {
        // SAFETY: loading liblsl runs its static initialisers, which only set up its own
        // state; every symbol below is declared with its signature in liblsl's lsl_c.h.
        unsafe {
            let library = libloading::Library::new(path)?;
            let version: LibraryVersion = *library.get(b"lsl_library_version\0")?;
            Ok(Self {
                path: path.to_owned(),
                version: version(),
                local_clock: *library.get(b"lsl_local_clock\0")?,
                create_streaminfo: *library.get(b"lsl_create_streaminfo\0")?,
                destroy_streaminfo: *library.get(b"lsl_destroy_streaminfo\0")?,
                create_outlet: *library.get(b"lsl_create_outlet\0")?,
                destroy_outlet: *library.get(b"lsl_destroy_outlet\0")?,
                push_sample_strtp: *library.get(b"lsl_push_sample_strtp\0")?,
                wait_for_consumers: *library.get(b"lsl_wait_for_consumers\0")?,
                have_consumers: *library.get(b"lsl_have_consumers\0")?,
                _library: library,
            })
        }
    }

    /// E.g. `liblsl 1.16 (/usr/lib/liblsl.so)`.
    fn describe(&self) -> String {
        format!(
            "liblsl {}.{} ({})",
            self.version / 100,
            self.version % 100,
            self.path.display()
        )
    }
}

/// Where liblsl is looked for: a path in [`LIBRARY_ENV_VARS`] (only that one, when
/// set), else the copy `scripts/setup.sh` installs with pylsl under the user cache, then the
/// system's library path.
fn candidates() -> Vec<PathBuf> {
    for var in LIBRARY_ENV_VARS {
        if let Some(path) = std::env::var_os(var).filter(|p| !p.is_empty()) {
            return vec![PathBuf::from(path)];
        }
    }
    let mut found = Vec::new();
    if let Some(cache) = dirs::cache_dir() {
        found.push(cache.join("tamer-lab/lsl/pylsl/lib/liblsl.so"));
    }
    found.extend(["liblsl.so.2", "liblsl.so"].map(PathBuf::from));
    found
}

/// One LSL marker outlet: a string stream a recorder finds by its name.
pub struct LslMarkers {
    lib: Liblsl,
    info: *mut c_void,
    outlet: *mut c_void,
    name: String,
    source_id: String,
}

// SAFETY: liblsl's outlets are thread-safe (its documentation: every push function may be
// called from any thread), and the handles are only destroyed in `drop`.
unsafe impl Send for LslMarkers {}
unsafe impl Sync for LslMarkers {}

impl LslMarkers {
    /// Loads liblsl and opens the outlet `name`. The source id names the stream, this program
    /// and the machine, so a recorder that lost the stream (a crash, then `study resume`)
    /// finds it again.
    pub fn open(name: &str) -> Result<Self, LslError> {
        let lib = Liblsl::load()?;
        let source_id = format!("tamer-lab/{name}@{}", hostname());
        let c_name = CString::new(name).map_err(|_| LslError::Name(name.into()))?;
        let source =
            CString::new(source_id.clone()).map_err(|_| LslError::Name(source_id.clone()))?;
        let kind = c"Markers";
        // SAFETY: the strings are NUL-terminated and outlive the calls, which copy them.
        let info = unsafe {
            (lib.create_streaminfo)(
                c_name.as_ptr(),
                kind.as_ptr(),
                1,
                IRREGULAR_RATE,
                CHANNEL_FORMAT_STRING,
                source.as_ptr(),
            )
        };
        // SAFETY: `info` is checked before use; chunk size 0 sends each marker on its own.
        let outlet = if info.is_null() {
            std::ptr::null_mut()
        } else {
            unsafe { (lib.create_outlet)(info, 0, MAX_BUFFERED) }
        };
        if outlet.is_null() {
            if !info.is_null() {
                // SAFETY: created above and not used again.
                unsafe { (lib.destroy_streaminfo)(info) };
            }
            return Err(LslError::Outlet {
                library: lib.describe(),
                name: name.into(),
            });
        }
        Ok(Self {
            lib,
            info,
            outlet,
            name: name.into(),
            source_id,
        })
    }

    /// Waits up to `timeout` for a recorder to connect; whether one has. Markers sent before
    /// a recorder connects are not sent to it later.
    pub fn wait_for_consumers(&self, timeout: Duration) -> bool {
        // SAFETY: the outlet lives until drop.
        unsafe { (self.lib.wait_for_consumers)(self.outlet, timeout.as_secs_f64()) != 0 }
    }

    /// Whether a recorder is connected now.
    pub fn has_consumers(&self) -> bool {
        // SAFETY: the outlet lives until drop.
        unsafe { (self.lib.have_consumers)(self.outlet) != 0 }
    }
}

impl MarkerSink for LslMarkers {
    fn clock(&self) -> f64 {
        // SAFETY: no arguments; liblsl's monotonic clock.
        unsafe { (self.lib.local_clock)() }
    }

    fn send(&self, marker: &str, timestamp: f64) -> Result<(), String> {
        let text = CString::new(marker).map_err(|_| format!("{marker:?} has a NUL byte"))?;
        let channels = [text.as_ptr()];
        // SAFETY: one channel, one NUL-terminated string that outlives the call (liblsl
        // copies it); pushthrough 1 sends it at once.
        let code =
            unsafe { (self.lib.push_sample_strtp)(self.outlet, channels.as_ptr(), timestamp, 1) };
        if code == 0 {
            Ok(())
        } else {
            Err(format!("liblsl error code {code}"))
        }
    }

    fn describe(&self) -> MarkerStream {
        MarkerStream {
            transport: "lsl".into(),
            name: self.name.clone(),
            source_id: self.source_id.clone(),
            library: self.lib.describe(),
            clock_offset: 0.0,
        }
    }
}

impl Drop for LslMarkers {
    fn drop(&mut self) {
        // SAFETY: both were created in `open` and are destroyed once, outlet first.
        unsafe {
            (self.lib.destroy_outlet)(self.outlet);
            (self.lib.destroy_streaminfo)(self.info);
        }
    }
}

/// This machine's name, for the source id (`localhost` if it has none).
fn hostname() -> String {
    let mut buffer = [0 as c_char; 256];
    // SAFETY: the buffer's length is passed; gethostname NUL-terminates within it on success.
    let ok = unsafe { libc::gethostname(buffer.as_mut_ptr(), buffer.len() - 1) } == 0;
    let name = if ok {
        // SAFETY: NUL-terminated by gethostname (the last byte stays 0 in any case).
        unsafe { CStr::from_ptr(buffer.as_ptr()) }
            .to_string_lossy()
            .into_owned()
    } else {
        String::new()
    };
    if name.is_empty() {
        "localhost".into()
    } else {
        name
    }
}
