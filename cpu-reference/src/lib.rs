//! attmc's reference models in f64: the oracle the WGSL shaders are checked against, the CPU
//! fallback engine and the single-run replay.
//!
//! Every model module has a WGSL twin of the same name under `shaders/shader/` (a shared
//! module, or a stage: `truth`, `bank` ↔ `pipeline`, `run`, `metrics`) and implements the
//! section of `SPEC.md` (and the thesis equation) its doc comments cite. Conventions (SPEC §1):
//! scalar-first quaternions, passive attitude matrices, `A(q ⊗ p) = A(q) A(p)`.

// Index loops mirror the WGSL twins line for line; iterator rewrites would hide that.
#![allow(clippy::needless_range_loop)]

pub mod bank;
pub mod constants;
pub mod control;
pub mod dynamics;
pub mod ekf;
pub mod estimator;
pub mod gyro;
pub mod kf;
pub mod lvlh;
pub mod mathfn;
pub mod mekf;
pub mod metrics;
pub mod params;
pub mod quaternion;
pub mod rng;
pub mod run;
pub mod smo;
pub mod star_tracker;
#[cfg(any(test, feature = "strategies"))]
pub mod strategies;
pub mod torques;
pub mod truth;

pub use nalgebra;
pub use params::InstanceParams;
pub use quaternion::Quat;
