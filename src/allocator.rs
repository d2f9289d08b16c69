//! glibc's malloc hands large freed blocks back to the kernel, so every training step faults
//! its multi-megabyte tensors in again, page by page. Keeping freed memory in the heap instead
//! took the MLP training step at B = 4096 on flex from about 50 to 39 ms on this 2-core machine
//! (before the fused bias + ELU op; same binary, with and without this call).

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
