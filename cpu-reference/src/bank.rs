//! The four estimators of one instance, those a campaign chose run side by side on the same
//! measurements (SPEC §4).

use crate::ekf::{self, Filter7};
use crate::estimator::StepInputs;
use crate::kf;
use crate::mekf::{self, Mekf};
use crate::params::InstanceParams;
use crate::smo::{self, Smo};

/// Estimator indices, in output order.
pub const KF: usize = 0;
/// EKF index.
pub const EKF: usize = 1;
/// MEKF index.
pub const MEKF: usize = 2;
/// SMO index.
pub const SMO: usize = 3;
/// Names, in index order.
pub const NAMES: [&str; 4] = ["kf", "ekf", "mekf", "smo"];
/// Index of the controller's slot in the per-run summaries beside the four estimators: the
/// true pointing error (true attitude against the desired one).
pub const CONTROL: usize = 4;
/// Summary slots: the four estimators, then the controller.
pub const SLOTS: usize = 5;
/// Slot names, in index order (the `estimator` column of stats.csv).
pub const SLOT_NAMES: [&str; SLOTS] = ["kf", "ekf", "mekf", "smo", "control"];

/// Which estimators a campaign runs (scenario `estimators.run`, CLI `--estimators`): only these
/// are stepped, measured and written; the controller's slot is always there.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct EstimatorSet(u8);

impl EstimatorSet {
    /// All four estimators (the default).
    pub const ALL: Self = Self(0b1111);

    /// The set of the estimators with these indices (each below 4).
    pub fn of(indices: impl IntoIterator<Item = usize>) -> Self {
        Self(indices.into_iter().fold(0, |bits, i| {
            assert!(i < 4, "estimator index {i}");
            bits | 1 << i
        }))
    }

    /// The set holding estimator `i` alone.
    pub fn only(i: usize) -> Self {
        Self(1 << i)
    }

    /// Whether estimator `i` is run.
    pub fn has(self, i: usize) -> bool {
        i < 4 && self.0 & (1 << i) != 0
    }

    /// Whether summary slot `i` is written (a chosen estimator, or the controller).
    pub fn has_slot(self, i: usize) -> bool {
        i == CONTROL || self.has(i)
    }

    /// The chosen estimators' indices, in index order.
    pub fn indices(self) -> impl Iterator<Item = usize> {
        (0..4).filter(move |&i| self.has(i))
    }

    /// The written summary slots, in index order.
    pub fn slots(self) -> impl Iterator<Item = usize> {
        (0..SLOTS).filter(move |&i| self.has_slot(i))
    }

    /// The chosen estimators' names, in index order.
    pub fn names(self) -> Vec<&'static str> {
        self.indices().map(|i| NAMES[i]).collect()
    }
}

impl Default for EstimatorSet {
    fn default() -> Self {
        Self::ALL
    }
}

/// KF, EKF, MEKF and SMO of one instance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bank {
    /// Linear KF.
    pub kf: Filter7,
    /// EKF.
    pub ekf: Filter7,
    /// MEKF (initialised at its first star-tracker measurement).
    pub mekf: Mekf,
    /// SMO.
    pub smo: Smo,
}

impl Bank {
    /// All estimators at their initial conditions (SPEC §4: KF/EKF/SMO at the configured q and
    /// rate with P0 = p0·I7; the MEKF waits for a measurement).
    pub fn new(p: &InstanceParams) -> Self {
        let e = &p.estimators;
        let q0 = e.initial_q_bl.normalized();
        Self {
            kf: Filter7::new(q0, e.initial_rate_rad_s, e.kf.p0),
            ekf: Filter7::new(q0, e.initial_rate_rad_s, e.ekf.p0),
            mekf: Mekf::default(),
            smo: Smo { w: e.initial_rate_rad_s, q: q0 },
        }
    }

    /// Advance the chosen estimators over one step with the same inputs (the others keep
    /// their initial state and are never read).
    pub fn step(&mut self, p: &InstanceParams, inputs: &StepInputs, set: EstimatorSet) {
        if set.has(KF) {
            kf::step(p, &mut self.kf, inputs);
        }
        if set.has(EKF) {
            ekf::step(p, &mut self.ekf, inputs);
        }
        if set.has(MEKF) {
            mekf::step(p, &mut self.mekf, inputs);
        }
        if set.has(SMO) {
            smo::step(p, &mut self.smo, inputs);
        }
    }

    /// Whether estimator `i`'s state is finite.
    pub fn is_finite(&self, i: usize) -> bool {
        match i {
            KF => self.kf.is_finite(),
            EKF => self.ekf.is_finite(),
            MEKF => self.mekf.is_finite(),
            _ => self.smo.is_finite(),
        }
    }
}
