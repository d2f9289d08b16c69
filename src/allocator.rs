//! glibc's malloc hands large freed blocks back to the kernel, so every training step faults
//! its multi-megabyte tensors in again, page by page: in a `perf` profile of the MLP training
//! step, the page faults were the largest cost after the matrix products. Keeping freed memory
//! in the heap removes them.

/// Keeps freed memory in the process for reuse: every allocation up to 256 MiB comes from the
/// heap, and the heap is not trimmed below 1 GiB of free space.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets two of malloc's tuning parameters; it is called before any
    // other thread exists.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}
