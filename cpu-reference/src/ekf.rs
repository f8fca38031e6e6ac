//! Extended Kalman filter on x = [q_BL (4); ω_BI (3)] (thesis §3.3.2, Lefferts 1982; SPEC §4).
//! Twin: `shaders/shader/ekf.wgsl` (GPU engine issue).
//!
//! Model: q̇_BL = ½ [0; ω_BI] ⊗ q_BL − ½ q_BL ⊗ [0; ω_LI] (the kinematics of eq 2.34 relative to
//! LVLH: the orbital-rate term), J ω̇ = −ω × (J ω) + T_c (eq 3.54 with the known control torque).
//! F of eq 3.7 re-evaluated at the estimate each step; measurements y = [q_BL,m; ω_gyro],
//! H = I7 (eq 3.60), one quaternion update per head, Joseph update (eq 3.31).

use crate::estimator::{StepInputs, all_finite, body_lvlh_attitude, lvlh_model, match_hemisphere};
use crate::lvlh;
use crate::params::{FilterTuning, InstanceParams};
use crate::quaternion::{Quat, skew};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// 7×7 matrix.
pub type M7 = SMatrix<f64, 7, 7>;
/// 7-vector.
pub type V7 = SVector<f64, 7>;

/// State and covariance of a 7-state attitude filter (also used by the linear KF).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filter7 {
    /// [q (4); ω (3)].
    pub x: V7,
    /// Covariance.
    pub p: M7,
}

impl Filter7 {
    /// Start at `q0`, `w0` with covariance `p0_diag` on every state (eq 4.2).
    pub fn new(q0: Quat, w0: Vector3<f64>, p0_diag: f64) -> Self {
        let x = V7::from_column_slice(&[q0.0[0], q0.0[1], q0.0[2], q0.0[3], w0.x, w0.y, w0.z]);
        Self { x, p: M7::identity() * p0_diag }
    }

    /// The attitude estimate (normalised).
    pub fn q(&self) -> Quat {
        Quat([self.x[0], self.x[1], self.x[2], self.x[3]])
    }

    /// The rate estimate.
    pub fn w(&self) -> Vector3<f64> {
        Vector3::new(self.x[4], self.x[5], self.x[6])
    }

    /// Whether state and covariance are finite.
    pub fn is_finite(&self) -> bool {
        all_finite(self.x.as_slice()) && all_finite(self.p.as_slice())
    }

    /// Covariance of the 3 small-angle attitude errors and the rate: [δθ; δω] = T [δq; δω],
    /// δθ = 2 Ξ(q̂)ᵀ δq.
    pub fn angle_rate_covariance(&self) -> SMatrix<f64, 6, 6> {
        let q = self.q();
        let xi = xi(&q);
        let mut t = SMatrix::<f64, 6, 7>::zeros();
        t.fixed_view_mut::<3, 4>(0, 0).copy_from(&(2.0 * xi.transpose()));
        t.fixed_view_mut::<3, 3>(3, 4).copy_from(&Matrix3::identity());
        t * self.p * t.transpose()
    }

    /// Joseph-form update (eq 3.22/3.31) with y − h = `residual`, rows `h` of H and noise `r`.
    pub fn update<const M: usize>(
        &mut self,
        h: &SMatrix<f64, M, 7>,
        r: &SMatrix<f64, M, M>,
        residual: &SVector<f64, M>,
    ) {
        let s = h * self.p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else {
            // A singular innovation covariance leaves the state as it is; divergence checks
            // catch a filter that stays broken.
            return;
        };
        let k = self.p * h.transpose() * s_inv;
        self.x += k * residual;
        let i_kh = M7::identity() - k * h;
        self.p = i_kh * self.p * i_kh.transpose() + k * r * k.transpose();
        self.p = 0.5 * (self.p + self.p.transpose());
    }

    /// Renormalise the quaternion part of the state.
    pub fn renormalise(&mut self) {
        let q = self.q().normalized();
        self.x.fixed_rows_mut::<4>(0).copy_from_slice(&q.0);
    }

    /// Sequential measurement updates with H = I7 (eq 3.60): the gyro rate on ω, then each
    /// available head's q_BL on q, each with its hemisphere matched to the estimate.
    pub fn update_all(&mut self, p: &InstanceParams, tuning: &FilterTuning, inputs: &StepInputs) {
        if let Some(w_m) = inputs.gyro {
            let mut h = SMatrix::<f64, 3, 7>::zeros();
            h.fixed_view_mut::<3, 3>(0, 4).copy_from(&Matrix3::identity());
            let r = Matrix3::identity() * tuning.r_gyro;
            self.update(&h, &r, &(w_m - self.w()));
        }
        for head in 0..p.star_tracker.n_heads as usize {
            if let Some(q_si) = inputs.heads[head] {
                let q_m = match_hemisphere(&body_lvlh_attitude(p, head, &q_si, inputs.t_s), &self.q());
                let mut h = SMatrix::<f64, 4, 7>::zeros();
                h.fixed_view_mut::<4, 4>(0, 0).copy_from(&SMatrix::<f64, 4, 4>::identity());
                let r = SMatrix::<f64, 4, 4>::identity() * tuning.r_quat;
                let res = SVector::<f64, 4>::from_column_slice(&q_m.0) - self.x.fixed_rows::<4>(0);
                self.update(&h, &r, &res);
                self.renormalise();
            }
        }
    }
}

/// Ξ(q) of eq 2.22 in this convention: ½ [0; ω] ⊗ q = ½ Ξ(q) ω, Ξ(q) = [−vᵀ; q0 I + [v×]].
pub fn xi(q: &Quat) -> SMatrix<f64, 4, 3> {
    let v = q.vector();
    let mut m = SMatrix::<f64, 4, 3>::zeros();
    m.fixed_view_mut::<1, 3>(0, 0).copy_from(&(-v.transpose()));
    m.fixed_view_mut::<3, 3>(1, 0).copy_from(&(Matrix3::identity() * q.scalar() + skew(&v)));
    m
}

/// Left-product matrix: L(p) q = p ⊗ q.
pub fn left(p: &Quat) -> SMatrix<f64, 4, 4> {
    SMatrix::<f64, 4, 4>::from_fn(|i, j| {
        let mut e = [0.0; 4];
        e[j] = 1.0;
        p.mul(&Quat(e)).0[i]
    })
}

/// Right-product matrix: R(p) q = q ⊗ p.
pub fn right(p: &Quat) -> SMatrix<f64, 4, 4> {
    SMatrix::<f64, 4, 4>::from_fn(|i, j| {
        let mut e = [0.0; 4];
        e[j] = 1.0;
        Quat(e).mul(p).0[i]
    })
}

/// The EKF model's time derivative f(x, u).
pub fn model(p: &InstanceParams, x: &V7, control_nm: &Vector3<f64>) -> V7 {
    let q = Quat([x[0], x[1], x[2], x[3]]);
    let w = Vector3::new(x[4], x[5], x[6]);
    let (qd, wd) = lvlh_model(p, &q, &w, control_nm);
    V7::from_column_slice(&[qd.0[0], qd.0[1], qd.0[2], qd.0[3], wd.x, wd.y, wd.z])
}

/// F = ∂f/∂x at x (eq 3.7 with the orbital-rate term).
pub fn jacobian(p: &InstanceParams, x: &V7) -> M7 {
    let q = Quat([x[0], x[1], x[2], x[3]]);
    let w = Vector3::new(x[4], x[5], x[6]);
    let w_li = Quat::from_parts(0.0, lvlh::omega_li(&p.orbit));
    let mut f = M7::zeros();
    let fqq = 0.5 * left(&Quat::from_parts(0.0, w)) - 0.5 * right(&w_li);
    f.fixed_view_mut::<4, 4>(0, 0).copy_from(&fqq);
    f.fixed_view_mut::<4, 3>(0, 4).copy_from(&(0.5 * xi(&q)));
    let j = &p.body.inertia;
    f.fixed_view_mut::<3, 3>(4, 4).copy_from(&(p.body.inertia_inv * (skew(&(j * w)) - skew(&w) * j)));
    f
}

/// RK4 of the model over dt with the control held.
pub fn propagate_state(p: &InstanceParams, x: &V7, dt: f64, u: &Vector3<f64>) -> V7 {
    let k1 = model(p, x, u);
    let k2 = model(p, &(x + k1 * (0.5 * dt)), u);
    let k3 = model(p, &(x + k2 * (0.5 * dt)), u);
    let k4 = model(p, &(x + k3 * dt), u);
    x + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * (dt / 6.0)
}

/// Second-order transition matrix Φ = I + F dt + ½ F² dt².
pub fn transition(f: &M7, dt: f64) -> M7 {
    M7::identity() + f * dt + f * f * (0.5 * dt * dt)
}

/// Discrete process noise: `q_quat`·dt on q, `q_rate`·dt on ω.
pub fn process_noise(t: &FilterTuning, dt: f64) -> M7 {
    let mut q = M7::zeros();
    for i in 0..4 {
        q[(i, i)] = t.q_quat * dt;
    }
    for i in 4..7 {
        q[(i, i)] = t.q_rate * dt;
    }
    q
}

/// One EKF step k → k+1: propagate with the control torque, then update with what was measured.
pub fn step(p: &InstanceParams, f: &mut Filter7, inputs: &StepInputs) {
    let tuning = &p.estimators.ekf;
    let dt = p.dt_s;
    let phi = transition(&jacobian(p, &f.x), dt);
    f.x = propagate_state(p, &f.x, dt, &inputs.control_nm);
    f.renormalise();
    f.p = phi * f.p * phi.transpose() + process_noise(tuning, dt);
    f.update_all(p, tuning, inputs);
}
