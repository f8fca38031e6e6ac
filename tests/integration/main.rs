//! attmc integration tests: one binary, one module per concern.

/// The campaign tool: sweeps, reports, replay, resume, shards and merge, cluster recipes.
mod campaign_tool;
/// End-to-end: the `attmc` command line.
mod cli;
/// The reference estimators (SPEC §4–§5).
mod estimators;
/// The scenario loader against the mutated-scenario corpus of tests/fuzz.
mod fuzz;
/// GPU campaigns against the reference campaign: statistics, summaries, invariance, batching.
mod gpu_campaign;
/// Truth, sensors and the four estimators on the GPU against the reference bank.
mod gpu_pipeline;
/// Full per-step traces of selected runs on the GPU against the reference, and their invariance.
mod gpu_trace;
/// The truth-and-sensors stage on the GPU against the reference (SPEC §9 tiers 2–4).
mod gpu_truth;
/// The error-free transformations of mathfn.wgsl inside a kernel.
mod mathfn_gpu;
/// Physics sanity of the reference truth model and sensors (SPEC §9 tier 5).
mod physics;
/// Tier 1 (SPEC §9): Philox blocks and normals, GPU vs reference.
mod rng_gpu;
/// The studies engineers run: chosen estimators, the loop closed on one.
mod studies;
