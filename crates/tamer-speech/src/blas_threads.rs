//! OpenBLAS's worker threads, told to sleep between products instead of spinning.
//!
//! whisper.cpp hands its large encoder products to OpenBLAS. After each product OpenBLAS's
//! workers spin for about 2^28 cycles (0.1 s) waiting for the next one, on the cores that
//! whisper.cpp's own threads need for the operations in between, which more than doubles
//! an utterance's transcription at two threads on two cores (RESULTS.md).
//!
//! OpenBLAS reads `OPENBLAS_THREAD_TIMEOUT` (the spin as a power of two of cycles, 4 to 30)
//! once, in its library constructor, before `main` runs; glibc's own initialiser resets the
//! environment after an executable's `.preinit_array`, so not even that is early enough. An
//! executable therefore calls [`restart_with_quiet_openblas`] first thing in `main`: it puts
//! the variable into the environment and executes itself again, once.

use std::os::unix::process::CommandExt;
use std::process::Command;

/// The variable OpenBLAS reads, and the spin it gets: the minimum, 2^4 cycles.
const VARIABLE: &str = "OPENBLAS_THREAD_TIMEOUT";
const MINIMUM_SPIN: &str = "4";

/// Unless `OPENBLAS_THREAD_TIMEOUT` is already set (by the user, or by an earlier call),
/// sets it to its minimum and replaces this process with a fresh run of the same executable
/// and arguments. Returns only when there is nothing to do or the restart failed (then the
/// program carries on with OpenBLAS's default spin, which is only slower).
///
/// # Safety
/// It sets an environment variable, which is only sound while no other thread reads or
/// writes the environment: call it first thing in `main`.
pub unsafe fn restart_with_quiet_openblas() {
    if std::env::var_os(VARIABLE).is_some() {
        return;
    }
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    // SAFETY: the caller guarantees that nothing else touches the environment yet.
    unsafe { std::env::set_var(VARIABLE, MINIMUM_SPIN) };
    let mut args = std::env::args_os();
    let arg0 = args.next().unwrap_or_else(|| exe.clone().into_os_string());
    // exec only returns on failure: then this process keeps going.
    let _failed = Command::new(&exe).arg0(arg0).args(args).exec();
}
