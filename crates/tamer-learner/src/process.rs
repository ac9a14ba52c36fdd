//! Process-wide settings that candle's CPU backend needs to run small networks fast.
//!
//! Three costs dwarfed the arithmetic of the learner's updates (measured with `perf` on the
//! learner bench):
//! - candle asks for its thread count on every matrix product, and without
//!   `RAYON_NUM_THREADS` in the environment that means parsing `/proc/cpuinfo` each time,
//!   which cost most of a greedy action.
//! - Split over two threads, a product of the update's size (3,520 x 64 by 64 x 64) spends
//!   more in waking and waiting for the other thread than it saves: a quarter of the
//!   update's profile was futex waits and wake-ups. The update instead splits a large batch
//!   itself, once per pass, into two halves on two threads (`HNetwork::forward_backward`).
//! - glibc's malloc gives blocks above 128 KiB their own `mmap` and returns them on free, so
//!   every activation of a 3,520-row minibatch (900 KB) was page-faulted in afresh and its
//!   unmapping interrupted the other core: raising the thresholds keeps that memory in the
//!   heap.
//!
//! RESULTS.md has what each setting saved (`cargo bench -p tamer-learner`).

/// Applies those settings: `RAYON_NUM_THREADS` = `matmul_threads` unless the user set it
/// (candle reads it for every matrix product; 1 suits the learner and the scorer, and
/// training the sentiment head on many sentences at once gains from more), and glibc's
/// mmap and trim thresholds at 64 and 128 MiB.
///
/// # Safety
/// It sets an environment variable, which is only sound while no other thread runs: call it
/// first thing in `main`.
pub unsafe fn prepare_process_for_small_networks(matmul_threads: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        let threads = matmul_threads.max(1).to_string();
        // SAFETY: the caller guarantees that no other thread is running yet.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", threads) };
    }
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; glibc serialises it internally.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 128 << 20);
    }
}
