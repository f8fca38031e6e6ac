//! The four estimators of one instance, run side by side on the same measurements (SPEC §4).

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

    /// Advance every estimator over one step with the same inputs.
    pub fn step(&mut self, p: &InstanceParams, inputs: &StepInputs) {
        kf::step(p, &mut self.kf, inputs);
        ekf::step(p, &mut self.ekf, inputs);
        mekf::step(p, &mut self.mekf, inputs);
        smo::step(p, &mut self.smo, inputs);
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
