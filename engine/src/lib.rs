//! attmc: Monte Carlo campaigns of spacecraft attitude estimation on the GPU.
//!
//! The host side: scenarios, adapters and dispatch, the campaign API and the `attmc` CLI.
//! The models live in `attmc-reference` (f64 oracle) and `attmc-shaders` (WGSL twins).

pub mod campaign;
pub mod cli;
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

pub mod gpu;
pub mod gpu_campaign;
pub mod gpu_pipeline;
pub mod gpu_truth;
pub mod job;
pub mod kernels;
pub mod output;
pub mod report;
pub mod scenario;
pub mod sweep;
pub mod trace;
pub mod validate;
