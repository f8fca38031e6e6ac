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

/// Runs `runs` of `s` with `seed` on `engine` through [`attmc::Campaign::run_on`]: the
/// statistics and the records in run order.
pub fn run_on(
    engine: &dyn attmc::Engine,
    s: &attmc::Scenario,
    seed: u64,
    runs: std::ops::Range<u32>,
    progress: impl FnMut(u32),
) -> Result<(attmc::EnsembleStats, Vec<attmc::RunRecord>), attmc::CampaignError> {
    let mut c = attmc::Campaign::new(s.clone(), 0);
    c.runs = runs;
    c.seed = seed;
    let out = c.run_on(engine, progress)?;
    Ok((out.stats, out.records))
}

/// [`run_on`] the CPU reference.
pub fn run_cpu(
    s: &attmc::Scenario,
    seed: u64,
    runs: std::ops::Range<u32>,
    progress: impl FnMut(u32),
) -> Result<(attmc::EnsembleStats, Vec<attmc::RunRecord>), attmc::CampaignError> {
    run_on(&attmc::backend::CpuEngine, s, seed, runs, progress)
}

/// [`run_on`] `gpu` at precision `R`, cut up as `o` says.
pub fn run_gpu<R: attmc::gpu::Real>(
    gpu: &GpuContext,
    s: &attmc::Scenario,
    seed: u64,
    runs: std::ops::Range<u32>,
    o: &attmc::GpuOptions,
    progress: impl FnMut(u32),
) -> Result<(attmc::EnsembleStats, Vec<attmc::RunRecord>), attmc::CampaignError> {
    run_on(&attmc::backend::GpuEngine::<R>::new(gpu, *o), s, seed, runs, progress)
}
