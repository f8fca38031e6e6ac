//! Shared helpers for the integration tests.

use attmc::gpu::{GpuContext, GpuError};

/// Opt-out variable: set to 1 to let GPU tests pass without an adapter (they say so loudly).
pub const ALLOW_NO_GPU: &str = "ATTMC_ALLOW_NO_GPU";

/// Open the GPU for a test. Without an adapter this panics with install instructions, unless
/// `ATTMC_ALLOW_NO_GPU=1`, in which case it prints why the test did nothing and returns `None`.
pub fn gpu_or_skip(test: &str) -> Option<GpuContext> {
    match GpuContext::new() {
        Ok(g) => Some(g),
        Err(GpuError::NoAdapter) if std::env::var(ALLOW_NO_GPU).as_deref() == Ok("1") => {
            eprintln!("SKIPPED {test}: no GPU adapter and {ALLOW_NO_GPU}=1");
            None
        }
        Err(e) => panic!("{test}: {e} (set {ALLOW_NO_GPU}=1 to skip GPU tests explicitly)"),
    }
}
