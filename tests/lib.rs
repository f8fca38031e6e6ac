//! Shared helpers for the integration tests.

use attmc::gpu::{GpuContext, GpuError};

/// Opt-out variable: set to 1 to let GPU tests pass without an adapter (they say so loudly).
pub const ALLOW_NO_GPU: &str = "ATTMC_ALLOW_NO_GPU";

/// The test process's one GPU context (shared so each shader compiles once per process:
/// llvmpipe needs ~18 s for the full pipeline).
static GPU: std::sync::OnceLock<Result<GpuContext, String>> = std::sync::OnceLock::new();

/// Open the GPU for a test. Without an adapter this panics with install instructions, unless
/// `ATTMC_ALLOW_NO_GPU=1`, in which case it prints why the test did nothing and returns `None`.
pub fn gpu_or_skip(test: &str) -> Option<&'static GpuContext> {
    let g = GPU.get_or_init(|| match GpuContext::new() {
        Ok(g) => Ok(g),
        Err(GpuError::NoAdapter) => Err("no adapter".into()),
        Err(e) => Err(e.to_string()),
    });
    match g {
        Ok(g) => Some(g),
        Err(e) if e == "no adapter" && std::env::var(ALLOW_NO_GPU).as_deref() == Ok("1") => {
            eprintln!("SKIPPED {test}: no GPU adapter and {ALLOW_NO_GPU}=1");
            None
        }
        Err(e) if e == "no adapter" => {
            panic!("{test}: {} (set {ALLOW_NO_GPU}=1 to skip GPU tests explicitly)", GpuError::NoAdapter)
        }
        Err(e) => panic!("{test}: {e}"),
    }
}
