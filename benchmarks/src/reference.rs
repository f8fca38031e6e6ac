//! The f64 reference (cpu-reference) timed the way the engine's CPU backend runs it: one
//! instance after another on one thread, or spread over all threads with rayon.

use attmc::scenario::Scenario;
use attmc_reference::bank::Bank;
use attmc_reference::estimator::StepInputs;
use attmc_reference::truth::{self, RunStreams, TruthState};
use attmc_reference::{InstanceParams, ekf, kf, mekf, smo};
use rayon::prelude::*;
use std::hint::black_box;
use std::time::Instant;

/// The campaign seed of every benchmark instance.
pub const SEED: u64 = 1;

/// Instances held at once (bounds memory at N = 10⁶: ~7 KB each).
const BLOCK: u64 = 4096;

/// One instance: its parameters, truth state, random streams and estimator bank.
#[derive(Clone)]
pub struct Inst {
    p: InstanceParams,
    s: TruthState,
    bank: Bank,
    rng: RunStreams,
}

impl Inst {
    /// Run `run` of the scenario at [`SEED`], at step 0.
    pub fn new(sc: &Scenario, run: u32) -> anyhow::Result<Self> {
        let (p, _) = sc.instance(SEED, run)?;
        Ok(Self { s: truth::initial_state(&p), bank: Bank::new(&p), rng: RunStreams::new(SEED, run), p })
    }

    /// One truth step (control, dynamics, gyro, star trackers): the estimators' inputs.
    fn truth_step(&mut self) -> StepInputs {
        let u = truth::control_torque(&self.p, &self.s, None);
        let m = truth::step(&self.p, &mut self.s, &u, &self.rng);
        StepInputs { t_s: truth::time_of(&self.p, self.s.step), control_nm: u, gyro: m.gyro, heads: m.heads }
    }

    /// `steps` steps of the full pipeline (truth, sensors, the four estimators).
    fn advance(&mut self, steps: u32) {
        for _ in 0..steps {
            let inputs = self.truth_step();
            self.bank.step(&self.p, &inputs, attmc_reference::bank::EstimatorSet::ALL);
        }
    }

    /// A value that depends on all the work (keeps it from being optimised away).
    fn checksum(&self) -> f64 {
        self.s.q_bi.0[0]
            + self.bank.kf.x[0]
            + self.bank.ekf.x[0]
            + self.bank.mekf.q.0[0]
            + self.bank.smo.q.0[0]
    }
}

/// Instances `b0..b1`, built and stepped once (the MEKF initialises at its first star-tracker
/// sample; that cheap step is left out of every timing, as on the GPU).
fn block(sc: &Scenario, b0: u64, b1: u64) -> anyhow::Result<Vec<Inst>> {
    let mut v: Vec<Inst> =
        (b0..b1).into_par_iter().map(|r| Inst::new(sc, r as u32)).collect::<Result<_, _>>()?;
    v.par_iter_mut().for_each(|i| i.advance(1));
    Ok(v)
}

/// Seconds for `n` instances × `steps` full-pipeline steps (after the first step), on one
/// thread or on all rayon threads; instances are built outside the timed region.
pub fn pipeline(sc: &Scenario, n: u64, steps: u32, parallel: bool) -> anyhow::Result<f64> {
    let mut secs = 0.0;
    let mut chk = 0.0;
    let mut b0 = 0;
    while b0 < n {
        let b1 = (b0 + BLOCK).min(n);
        let mut v = block(sc, b0, b1)?;
        let t0 = Instant::now();
        if parallel {
            v.par_iter_mut().for_each(|i| i.advance(steps));
        } else {
            v.iter_mut().for_each(|i| i.advance(steps));
        }
        secs += t0.elapsed().as_secs_f64();
        chk += v.iter().map(Inst::checksum).sum::<f64>();
        b0 = b1;
    }
    black_box(chk);
    Ok(secs)
}

/// Seconds per stage on one thread for `n` instances × `steps` steps: truth and sensors alone,
/// then each estimator alone on those recorded inputs, then the four as the bank runs them.
pub fn stages(sc: &Scenario, n: u64, steps: u32) -> anyhow::Result<Vec<(&'static str, f64)>> {
    let mut v = block(sc, 0, n)?;
    let mut chk = 0.0;
    let t0 = Instant::now();
    let inputs: Vec<Vec<StepInputs>> =
        v.iter_mut().map(|i| (0..steps).map(|_| i.truth_step()).collect()).collect();
    let truth_s = t0.elapsed().as_secs_f64();
    let mut out = vec![("truth+sensors", truth_s)];
    macro_rules! time {
        ($name:expr, $field:ident, $step:path, $sum:expr) => {{
            let mut states: Vec<_> = v.iter().map(|i| i.bank.$field).collect();
            let t0 = Instant::now();
            for ((i, x), inp) in v.iter().zip(&mut states).zip(&inputs) {
                for s in inp {
                    $step(&i.p, x, s);
                }
            }
            out.push(($name, t0.elapsed().as_secs_f64()));
            chk += states.iter().map($sum).sum::<f64>();
        }};
    }
    time!("kf", kf, kf::step, |x| x.x[0]);
    time!("ekf", ekf, ekf::step, |x| x.x[0]);
    time!("mekf", mekf, mekf::step, |x| x.q.0[0]);
    time!("smo", smo, smo::step, |x| x.q.0[0]);
    let mut banks: Vec<Bank> = v.iter().map(|i| i.bank).collect();
    let t0 = Instant::now();
    for ((i, b), inp) in v.iter().zip(&mut banks).zip(&inputs) {
        for s in inp {
            b.step(&i.p, s, attmc_reference::bank::EstimatorSet::ALL);
        }
    }
    out.push(("four estimators (bank)", t0.elapsed().as_secs_f64()));
    chk += banks.iter().map(|b| b.mekf.q.0[0]).sum::<f64>();
    black_box(chk);
    Ok(out)
}

/// Bytes the reference holds per instance while stepping (parameters, truth state, random
/// streams, estimator bank).
pub fn bytes_per_instance() -> usize {
    std::mem::size_of::<Inst>()
}
