//! The CPU engine: the f64 reference on every core (rayon), runs folded in instance order so a
//! campaign's numbers do not depend on the threads.

use super::{Backend, Engine, Outcome};
use crate::campaign::{CampaignError, EnsembleStats, Instance, RunRecord, log_times, settings};
use crate::output::trace::{RunTrace, TraceStep};
use crate::scenario::Scenario;
use attmc_reference::run::{self, RunOutput};
use attmc_shaders::Precision;
use rayon::prelude::*;

/// The f64 reference on the global rayon pool.
#[derive(Clone, Copy, Debug, Default)]
pub struct CpuEngine;

impl Engine for CpuEngine {
    fn backend(&self) -> Backend {
        Backend::Cpu
    }

    fn precision(&self) -> Precision {
        Precision::F64
    }

    fn device(&self) -> String {
        format!("reference ({} threads)", rayon::current_num_threads())
    }

    fn run(
        &self,
        scenario: &Scenario,
        seed: u64,
        instances: Vec<Instance>,
        groups: usize,
        progress: &mut dyn FnMut(u32),
    ) -> Result<Outcome, CampaignError> {
        let set = settings(scenario);
        let mut stats = vec![EnsembleStats::new(log_times(scenario, &set)); groups];
        let mut records = Vec::with_capacity(instances.len());
        // Bounded memory: a batch of runs in parallel, folded in instance order.
        let batch = (rayon::current_num_threads() * 4).max(1);
        let mut done = 0;
        for block in instances.chunks(batch) {
            if crate::campaign::stop_requested() {
                return Err(CampaignError::Interrupted);
            }
            let outs: Vec<RunOutput> =
                block.par_iter().map(|i| run::simulate(&i.params, seed, i.run, &set)).collect();
            for (i, out) in block.iter().zip(outs) {
                stats[i.group].add(&out);
                records.push(RunRecord {
                    run: i.run,
                    draws: i.draws.clone(),
                    summary: out.summary,
                    mekf_mis_err_arcsec: out.mekf_mis_err_arcsec,
                });
            }
            done += block.len() as u32;
            progress(done);
        }
        Ok((stats, records))
    }

    /// By the reference's `simulate_traced`.
    fn trace(&self, scenario: &Scenario, seed: u64, run: u32) -> Result<RunTrace, CampaignError> {
        let (p, _) = scenario.instance(seed, run)?;
        let set = settings(scenario);
        let mut steps = Vec::with_capacity(set.steps as usize);
        run::simulate_traced(&p, seed, run, &set, |v| steps.push(TraceStep::from_view(&p, v)));
        Ok(RunTrace { run, precision: Precision::F64, steps })
    }
}
