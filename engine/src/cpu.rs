//! The CPU engine: the reference models run per instance, in parallel across runs (rayon).

use crate::scenario::{Scenario, ScenarioError, Timing};
use attmc_reference::nalgebra::Vector3;
use attmc_reference::params::InstanceParams;
use attmc_reference::quaternion::Quat;
use attmc_reference::truth::{self, Measurements, RunStreams, TruthState};
use rayon::prelude::*;

/// One logged sample of a run's truth and sensor outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthSample {
    /// Step index.
    pub step: u32,
    /// Time, s.
    pub t_s: f64,
    /// Truth state at this step.
    pub state: TruthState,
    /// q_BL.
    pub q_bl: Quat,
    /// ω_BL, rad/s.
    pub w_bl: Vector3<f64>,
    /// Sensor outputs produced at this step (none at t = 0).
    pub meas: Measurements,
}

/// Simulate one run's truth and sensors with the controller fed the true state (thesis §4.1),
/// calling `log` at t = 0 and every `log_period_steps` steps.
pub fn simulate_truth(
    p: &InstanceParams,
    seed: u64,
    run: u32,
    timing: &Timing,
    mut log: impl FnMut(TruthSample),
) {
    let rng = RunStreams::new(seed, run);
    let mut s = truth::initial_state(p);
    let mut emit = |s: &TruthState, meas: Measurements| {
        let (q_bl, w_bl) = truth::relative_to_lvlh(p, s);
        log(TruthSample { step: s.step, t_s: truth::time_of(p, s.step), state: *s, q_bl, w_bl, meas });
    };
    emit(&s, Measurements { gyro: None, heads: [None; 3] });
    for _ in 0..timing.steps {
        let u = truth::control_torque(p, &s, None);
        let meas = truth::step(p, &mut s, &u, &rng);
        if s.step.is_multiple_of(timing.log_period_steps) {
            emit(&s, meas);
        }
    }
}

/// The logged samples of runs `runs` of a scenario, computed in parallel, in run order.
pub fn truth_runs(
    scenario: &Scenario,
    seed: u64,
    runs: std::ops::Range<u32>,
) -> Result<Vec<(u32, Vec<TruthSample>)>, ScenarioError> {
    let timing = scenario.timing();
    let params: Vec<(u32, InstanceParams)> =
        runs.map(|r| scenario.instance(seed, r).map(|(p, _)| (r, p))).collect::<Result<_, _>>()?;
    Ok(params
        .par_iter()
        .map(|(r, p)| {
            let mut out = Vec::with_capacity((timing.steps / timing.log_period_steps + 1) as usize);
            simulate_truth(p, seed, *r, &timing, |s| out.push(s));
            (*r, out)
        })
        .collect())
}
