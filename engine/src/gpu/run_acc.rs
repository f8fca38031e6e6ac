//! Host twins of the run accumulators and the `run` stage's constants
//! (`shaders/shader/shared/run_acc.wgsl`, `run.wgsl`): the reference's `RunAcc` as the GPU
//! keeps it, flags and counts as reals.

use super::Real;
use super::real::real_pod;
use attmc_reference::bank::SLOTS;
use attmc_reference::mekf::CALIBRATED_HEADS;
use attmc_reference::nalgebra::Vector3;
use attmc_reference::run::{N_METRICS, RunAcc, RunSettings};
use bytemuck::{Pod, Zeroable};

/// Workspace reals per instance of the `run` stage's NEES solver (a shared constant).
pub const RUN_WORK_REALS: usize = attmc_reference::constants::RUN_WORK as usize;

/// Twin of WGSL `RunUniformGpu` (shaders/shared/run_acc.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunUniformGpu<R> {
    /// Convergence threshold, rad.
    pub convergence_rad: R,
    /// A quiet NaN.
    pub nan: R,
}

/// Twin of WGSL `RunAccGpu` (shaders/shared/run_acc.wgsl): run.rs `RunAcc`, flags and counts
/// as reals; the first six per slot (four estimators, the controller), the rest per estimator.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunAccGpu<R> {
    /// Σ e² of the logged window errors, rad².
    pub sum_sq: [R; SLOTS],
    /// Logged samples in the window.
    pub n_win: [R; SLOTS],
    /// Window maximum, rad.
    pub max_err: [R; SLOTS],
    /// Last logged time at or above the convergence threshold, s.
    pub last_above: [R; SLOTS],
    /// 1 when the latest sample was at or above it.
    pub above_now: [R; SLOTS],
    /// 1 once non-finite.
    pub non_finite: [R; SLOTS],
    /// Σ thesis residual, (e·2 + h)·3 + axis, rad.
    pub mis_sum: [R; 24],
    /// Residual counts, e·2 + h.
    pub mis_n: [R; 8],
    /// Σ squared step-to-step changes of the attitude-error vector, rad².
    pub chat_sum_sq: [R; 4],
    /// Differences in `chat_sum_sq`.
    pub chat_n: [R; 4],
    /// The previous window step's attitude-error vector, e·3 + axis.
    pub prev_err: [R; 12],
    /// 1 where `prev_err` holds one.
    pub has_prev: [R; 4],
}

/// Twin of WGSL `LogUniformGpu` (shaders/run.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct LogUniformGpu {
    /// Instances.
    pub count: u32,
    /// The step just reached.
    pub step: u32,
    /// Row of the metrics buffer (logged sample index).
    pub slot: u32,
    /// 1 when `step` is in the steady window.
    pub in_window: u32,
}

real_pod!(RunUniformGpu, RunAccGpu);

impl<R: Real> RunUniformGpu<R> {
    /// From a campaign's run settings.
    pub fn new(set: &RunSettings) -> Self {
        Self { convergence_rad: R::from_f64(set.convergence_rad), nan: R::from_f64(f64::NAN) }
    }
}

impl<R: Real> RunAccGpu<R> {
    /// The reference's accumulators, widened to f64.
    pub fn to_run_acc(&self) -> RunAcc {
        let f = |v: R| v.to_f64();
        let mut a = RunAcc::default();
        for e in 0..SLOTS {
            a.sum_sq[e] = f(self.sum_sq[e]);
            a.n_win[e] = f(self.n_win[e]) as u32;
            a.max_err[e] = f(self.max_err[e]);
            a.last_above[e] = f(self.last_above[e]);
            a.above_now[e] = f(self.above_now[e]) != 0.0;
            a.non_finite[e] = f(self.non_finite[e]) != 0.0;
        }
        for e in 0..4 {
            for h in 0..CALIBRATED_HEADS {
                let b = (e * 2 + h) * 3;
                a.mis_sum[e][h] =
                    Vector3::new(f(self.mis_sum[b]), f(self.mis_sum[b + 1]), f(self.mis_sum[b + 2]));
                a.mis_n[e][h] = f(self.mis_n[e * 2 + h]) as u32;
            }
            a.chat_sum_sq[e] = f(self.chat_sum_sq[e]);
            a.chat_n[e] = f(self.chat_n[e]) as u32;
            a.prev_err[e] = (f(self.has_prev[e]) != 0.0).then(|| {
                Vector3::new(
                    f(self.prev_err[3 * e]),
                    f(self.prev_err[3 * e + 1]),
                    f(self.prev_err[3 * e + 2]),
                )
            });
        }
        a
    }
}

const _: () = assert!(
    CALIBRATED_HEADS == 2 && N_METRICS == 66 && SLOTS == 5,
    "run_acc.wgsl's per-head arrays and run.wgsl's metric columns are written for this layout"
);

#[cfg(test)]
mod tests {
    use super::*;
    use attmc_shaders::{Precision, RUN};

    macro_rules! all {
        ($r:ty, $p:expr) => {
            check_layout!(RUN, RunUniformGpu<$r>, "RunUniformGpu", $p, [convergence_rad, nan]);
            // One shared module (run_acc.wgsl) declares it for the pipeline and run stages.
            check_layout!(
                RUN,
                RunAccGpu<$r>,
                "RunAccGpu",
                $p,
                [
                    sum_sq,
                    n_win,
                    max_err,
                    last_above,
                    above_now,
                    non_finite,
                    mis_sum,
                    mis_n,
                    chat_sum_sq,
                    chat_n,
                    prev_err,
                    has_prev,
                ]
            );
            check_layout!(RUN, LogUniformGpu, "LogUniformGpu", $p, [count, step, slot, in_window]);
        };
    }

    #[test]
    fn host_structs_match_their_wgsl_twins() {
        all!(f32, Precision::F32);
        all!(f64, Precision::F64);
    }

    /// Zeroed accumulators (how the batch allocates them) are the reference's fresh ones.
    #[test]
    fn zeroed_accumulators_are_a_fresh_run_acc() {
        assert_eq!(RunAccGpu::<f32>::zeroed().to_run_acc(), RunAcc::default());
        assert_eq!(RunAccGpu::<f64>::zeroed().to_run_acc(), RunAcc::default());
    }
}
