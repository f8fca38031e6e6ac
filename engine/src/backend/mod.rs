//! The backend layer: where a campaign's instances run. One trait, [`Engine`], with a CPU
//! implementation (the f64 reference on every core) and a GPU implementation generic over the
//! shader real; [`Campaign`](crate::Campaign), [`Job`](crate::Job), the sweep and `validate`
//! all run through it. The backend choice (`auto`), the precision `match` and the description
//! of the device exist here once.

mod cpu;
mod gpu;

pub use cpu::CpuEngine;
pub use gpu::GpuEngine;

use crate::campaign::{CampaignError, EnsembleStats, Instance, RunRecord};
use crate::gpu::{GpuContext, GpuOptions};
use crate::output::trace::RunTrace;
use crate::scenario::Scenario;
use attmc_shaders::Precision;

/// Where a campaign runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum Backend {
    /// A hardware GPU when there is one; otherwise the reference on the CPU. With only
    /// software Vulkan (llvmpipe) a one-run job is many times slower on the adapter than on the
    /// CPU (start-up, shader compilation) and a large campaign is at best about twice as fast
    /// (benchmarks/README.md), so `auto` keeps to the CPU there.
    Auto,
    /// The f64 reference models on all CPU cores.
    Cpu,
    /// The WGSL pipeline on the best adapter: a real GPU first, then software Vulkan
    /// (ATTMC_ADAPTER picks another).
    Gpu,
}

impl Backend {
    /// `auto`, `cpu` or `gpu`, as the command line and `campaign.json` spell it.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Cpu => "cpu",
            Backend::Gpu => "gpu",
        }
    }

    /// The backend `name` spells, if any.
    pub fn from_name(name: &str) -> Option<Backend> {
        [Backend::Auto, Backend::Cpu, Backend::Gpu].into_iter().find(|b| b.name() == name)
    }

    /// The concrete backend this choice is with `gpu` at hand: `auto` takes a hardware adapter
    /// and never a software one (the one rule of `auto`).
    pub fn with(self, gpu: Option<&GpuContext>) -> Backend {
        match (self, gpu) {
            (Backend::Auto, Some(g)) if !g.report.is_software() => Backend::Gpu,
            (Backend::Auto, _) => Backend::Cpu,
            (b, _) => b,
        }
    }

    /// Resolve the choice: `cpu` opens nothing; `gpu` opens the best adapter or fails saying
    /// how to get one; `auto` opens a hardware adapter when there is one and otherwise runs on
    /// the CPU. Returns the concrete backend, the adapter and, when `auto` passed over a
    /// software adapter, a note for the user saying so.
    pub fn resolve(self) -> Result<Resolved, CampaignError> {
        match self {
            Backend::Cpu => Ok(Resolved { backend: Backend::Cpu, gpu: None, note: None }),
            Backend::Gpu => Ok(Resolved { backend: Backend::Gpu, gpu: Some(GpuContext::new()?), note: None }),
            Backend::Auto => Ok(match GpuContext::new() {
                Ok(g) if Backend::Auto.with(Some(&g)) == Backend::Gpu => {
                    Resolved { backend: Backend::Gpu, gpu: Some(g), note: None }
                }
                Ok(g) => Resolved {
                    backend: Backend::Cpu,
                    note: Some(format!(
                        "only a software adapter ({}) is present; running on the CPU reference, \
                         which is faster here (--backend gpu forces the adapter)",
                        g.report.name
                    )),
                    gpu: None,
                },
                Err(_) => Resolved { backend: Backend::Cpu, gpu: None, note: None },
            }),
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A resolved backend choice.
pub struct Resolved {
    /// `Cpu` or `Gpu`.
    pub backend: Backend,
    /// The opened adapter (with `Gpu`).
    pub gpu: Option<GpuContext>,
    /// What the user should be told about the choice, if anything.
    pub note: Option<String>,
}

/// Statistics per group and records in instance order, as every engine returns them.
pub type Outcome = (Vec<EnsembleStats>, Vec<RunRecord>);

/// What every backend does. A run's results depend only on its index, its parameters and the
/// seed, never on the batch, the shard or the threads that compute it (to rounding between
/// precisions and backends).
pub trait Engine {
    /// `Cpu` or `Gpu`.
    fn backend(&self) -> Backend;
    /// The arithmetic precision (f64 on the CPU).
    fn precision(&self) -> Precision;
    /// Where it runs: the adapter's name, or `reference (N threads)`.
    fn device(&self) -> String;
    /// Run `instances` (timing from `scenario`); statistics per group (`groups` of them,
    /// folded in instance order), records in instance order; `progress` is told how many
    /// instances are done.
    fn run(
        &self,
        scenario: &Scenario,
        seed: u64,
        instances: Vec<Instance>,
        groups: usize,
        progress: &mut dyn FnMut(u32),
    ) -> Result<Outcome, CampaignError>;
    /// The full per-step trace of run `run` of `scenario` with `seed`.
    fn trace(&self, scenario: &Scenario, seed: u64, run: u32) -> Result<RunTrace, CampaignError>;

    /// One line for the user: what runs and where.
    fn describe(&self) -> String {
        match self.backend() {
            Backend::Gpu => format!("GPU adapter {} ({})", self.device(), self.precision()),
            _ => format!("backend cpu, f64 {}", self.device()),
        }
    }
}

/// The engine for `backend` at `precision` (the CPU is always f64): on the GPU, `gpu` is the
/// adapter to use (a `Gpu` backend without one is an error; resolve the choice first with
/// [`Backend::resolve`]; `auto` with an adapter at hand is decided by [`Backend::with`]). This is
/// the one place the precision picks the shader real.
pub fn engine<'g>(
    backend: Backend,
    precision: Precision,
    options: GpuOptions,
    gpu: Option<&'g GpuContext>,
) -> Result<Box<dyn Engine + 'g>, CampaignError> {
    match (backend.with(gpu), gpu) {
        (Backend::Gpu, Some(g)) => Ok(match precision {
            Precision::F32 => Box::new(GpuEngine::<f32>::new(g, options)),
            Precision::F64 => Box::new(GpuEngine::<f64>::new(g, options)),
        }),
        (Backend::Gpu, None) => Err(CampaignError::Gpu(crate::gpu::GpuError::NoAdapter)),
        _ => Ok(Box::new(CpuEngine)),
    }
}
