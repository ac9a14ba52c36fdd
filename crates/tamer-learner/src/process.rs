//! Process-wide settings that candle's CPU backend needs to run small networks fast.
//!
//! Two costs dwarfed the arithmetic of the learner's updates (measured with `perf` on the
//! learner bench, 2-core EPYC):
//! - candle asks for its thread count on every matrix product, and without
//!   `RAYON_NUM_THREADS` in the environment that means parsing `/proc/cpuinfo` each time:
//!   a greedy action took 108 us, of which about 100 us was that parse (10 us with it set).
//! - glibc's malloc gives blocks above 128 KiB their own `mmap` and returns them on free, so
//!   every activation of a 3,520-row minibatch (900 KB) was page-faulted in afresh and its
//!   unmapping interrupted the other core: raising the thresholds keeps that memory in the
//!   heap (an update 11.8 -> 8.4 ms).

/// Applies both settings: `RAYON_NUM_THREADS` = the available parallelism (candle's own
/// default, computed once) unless the user set it, and glibc's mmap and trim thresholds at
/// 64 and 128 MiB.
///
/// # Safety
/// It sets an environment variable, which is only sound while no other thread runs: call it
/// first thing in `main`.
pub unsafe fn prepare_process_for_small_networks() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        let threads = std::thread::available_parallelism().map_or(1, usize::from);
        // SAFETY: the caller guarantees that no other thread is running yet.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", threads.to_string()) };
    }
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; glibc serialises it internally.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 128 << 20);
    }
}
