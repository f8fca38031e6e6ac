//! attmc integration tests: one binary, one module per concern.

/// Tier 1 (SPEC §9): Philox blocks and normals, GPU vs reference.
mod rng_gpu;
/// Physics sanity of the reference truth model and sensors (SPEC §9 tier 5).
mod physics;
