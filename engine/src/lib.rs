//! attmc: Monte Carlo campaigns of spacecraft attitude estimation on the GPU.
//!
//! The host side: scenarios ([`Scenario`]), campaigns ([`Campaign`], [`Job`]) on a backend
//! ([`Backend`], [`backend::Engine`]: the f64 reference on the CPU or the WGSL pipeline on an
//! adapter), their outputs, sweeps and the `attmc` CLI. The models live in `attmc-reference`
//! (the f64 oracle) and `attmc-shaders` (their WGSL twins).
//!
//! ```
//! use attmc::{Backend, Campaign, Scenario};
//! let mut scenario = Scenario::load("thesis-case1").unwrap().with_estimators("ekf,smo").unwrap();
//! scenario.duration_s = 3.0;
//! let set = scenario.estimator_set();
//! let mut campaign = Campaign::new(scenario, 4);
//! campaign.backend = Backend::Cpu;
//! let result = campaign.run(None, |_| {}).unwrap();
//! // One headline row per estimator run, then the controller's (its true pointing error).
//! let names: Vec<&str> = attmc::headline(&result.records, set).iter().map(|h| h.estimator).collect();
//! assert_eq!(names, ["ekf", "smo", "control"]);
//! assert_eq!(result.stats.times_s.len(), 3); // logged once a second
//! ```

/// Layout check of a host `#[repr(C)]` struct against its WGSL twin as naga lays it out.
#[cfg(test)]
#[macro_export]
macro_rules! check_layout {
    ($stage:expr, $ty:ty, $wgsl:literal, $p:expr, [$($f:ident),* $(,)?]) => {{
        let l = attmc_shaders::validate(&$stage, $p).unwrap().struct_layout($wgsl).unwrap();
        assert_eq!(l.size as usize, std::mem::size_of::<$ty>(), "{} size", $wgsl);
        let host: Vec<(String, usize)> = vec![$((stringify!($f).to_string(), std::mem::offset_of!($ty, $f))),*];
        let wgsl: Vec<(String, usize)> = l.members.iter().map(|(n, o)| (n.clone(), *o as usize)).collect();
        assert_eq!(wgsl, host, "{} members", $wgsl);
    }};
}

pub mod backend;
pub mod campaign;
pub mod cli;
pub mod gpu;
pub mod output;
pub mod scenario;
pub mod sweep;
pub mod validate;

pub use attmc_shaders::Precision;
pub use backend::{Backend, Engine};
pub use campaign::{
    Campaign, CampaignError, CampaignResult, EnsembleStats, Headline, Job, JobError, RunRecord, Shard,
    headline,
};
pub use gpu::{GpuContext, GpuError, GpuOptions};
pub use scenario::{Scenario, ScenarioError};
