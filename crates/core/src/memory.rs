//! How the process keeps the memory it frees.
//!
//! A training step (and a SLAM or annotation pass) allocates and frees the same large buffers
//! over and over. With glibc's defaults, a freed buffer above the mmap threshold goes back to
//! the kernel, and so does the top of a heap above the trim threshold; the next allocation of
//! that size faults in fresh pages, which the kernel zeroes. Measured on the host training
//! engine (2 cores, one-frame `cpu` steps): 13 % of the step in the kernel's page clearing,
//! and 4.0 s of system time against 1.7 s with the settings below, for both engines alike.

/// Allocations up to this size come from the heap (glibc's largest mmap threshold on 64-bit
/// targets; larger ones are still mapped and unmapped).
pub const MMAP_THRESHOLD: usize = 32 << 20;

/// Keeps freed memory in the process for the next allocation: a fixed mmap threshold of
/// [`MMAP_THRESHOLD`] and no trimming of the heaps. The resident memory then stays at its peak
/// instead of following each step up and down. Returns whether the allocator took the
/// settings (always `false` off glibc, where nothing is changed).
pub fn retain_freed_memory() -> bool {
    set()
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
fn set() -> bool {
    // SAFETY: `mallopt` only sets the allocator's tuning parameters; it takes the allocator's
    // own lock, so it is sound at any time and from any thread, and reads no memory of ours.
    let (mmap, trim) = unsafe {
        (
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD as libc::c_int),
            libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX),
        )
    };
    mmap == 1 && trim == 1
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn set() -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glibc_takes_the_settings_and_allocation_still_works() {
        let took = retain_freed_memory();
        assert_eq!(took, cfg!(all(target_os = "linux", target_env = "gnu")));
        // a buffer above the old default threshold, freed and allocated again
        for n in [1usize << 20, 8 << 20, 40 << 20] {
            let v = vec![1.0f32; n / 4];
            assert_eq!(v.iter().map(|&x| f64::from(x)).sum::<f64>(), (n / 4) as f64);
        }
    }
}
