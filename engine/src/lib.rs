//! attmc: Monte Carlo campaigns of spacecraft attitude estimation on the GPU.
//!
//! The host side: scenarios, adapters and dispatch, the campaign API and the `attmc` CLI.
//! The models live in `attmc-reference` (f64 oracle) and `attmc-shaders` (WGSL twins).

pub mod campaign;
pub mod cli;
pub mod cpu;
pub mod gpu;
pub mod gpu_pipeline;
pub mod gpu_truth;
pub mod kernels;
pub mod output;
pub mod scenario;
