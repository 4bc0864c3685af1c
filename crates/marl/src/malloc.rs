//! Allocator tuning for the update loop: candle allocates and frees activation buffers of
//! ≥ 128 KiB dozens of times per update, which glibc would map and unmap every time.
//!
//! The setting is process-wide, so it is decided once per process, not by a learner: the
//! `skillgraph` binary applies it at start-up for its training, evaluation and worker commands,
//! and `serve` only when its configuration says so (`tune_allocator`, off by default: the server
//! is long-running and the thresholds keep freed memory). The measurement behind the decision is
//! in docs/decisions/README.md.

use std::sync::Once;

/// Keep blocks up to this size in the heap instead of fresh mappings (bytes).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const MMAP_THRESHOLD: libc::c_int = 64 << 20;
/// Trim the heap top only beyond this much free memory (bytes).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const TRIM_THRESHOLD: libc::c_int = 256 << 20;

static TUNE: Once = Once::new();

/// Raises glibc's mmap and trim thresholds once per process so the update loop reuses heap
/// memory instead of page-faulting on every buffer. A no-op on other platforms. Call it from
/// `main`, before threads start allocating.
pub fn tune_for_training() {
    TUNE.call_once(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: mallopt only changes allocator parameters; called once, before the training
        // threads allocate, and any failure leaves glibc's defaults in place.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD);
            libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD);
        }
    });
}
