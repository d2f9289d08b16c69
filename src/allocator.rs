//! glibc's malloc hands large freed blocks back to the kernel, so every training step faults
//! its multi-megabyte tensors in again, page by page: in a `perf` profile of the MLP training
//! step, the page faults were the largest cost after the matrix products. Keeping freed memory
//! in the heap removes them.
//!
//! The training loop's tensors are allocated on rayon's worker threads too (the objective's
//! training runs beside PPO's epochs), and glibc gives each thread its own arena, which grows in
//! heaps of at most 64 MiB and unmaps each heap but its first once it is empty, whatever the trim
//! threshold: at 4096 envs, where a minibatch's activations are 25 MB a layer, the update's
//! tensors were faulted in anew at every step. One arena for all threads keeps them in the heap.

/// Keeps freed memory in the process for reuse: every allocation up to 256 MiB comes from the
/// heap (32 MiB where a glibc refuses so high a threshold, as older ones do; the paper config's
/// largest tensors are 25 MB), one heap for all threads, which is not trimmed below 1 GiB of
/// free space.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets malloc's tuning parameters. It runs first in `main`, before any
    // other thread exists: glibc reads the arena limit when a thread first needs an arena.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1);
        if libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20) == 0 {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        }
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}
