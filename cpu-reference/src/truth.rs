//! The per-instance truth step: control, RK4 dynamics, then the sensors (SPEC §2–§3).
//! Twin: `shaders/truth.wgsl`.
//!
//! Fixed-size and heap-free, in the shape the shader mirrors: a state struct, the parameters,
//! and the random-stream context.

use crate::constants::{MAX_HEADS, STREAM_GYRO, STREAM_STR_HEAD0};
use crate::control;
use crate::dynamics;
use crate::gyro;
use crate::lvlh;
use crate::params::InstanceParams;
use crate::quaternion::{Quat, ZERO};
use crate::rng::StreamCtx;
use crate::star_tracker;
use nalgebra::Vector3;

/// Truth state of one instance at step k (time k·dt).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthState {
    /// Step index k.
    pub step: u32,
    /// q_BI.
    pub q_bi: Quat,
    /// ω_BI in body axes, rad/s.
    pub w_bi: Vector3<f64>,
    /// Gyro bias β at the last gyro sample, rad/s.
    pub gyro_bias: Vector3<f64>,
    /// q_BI at the last gyro sample (start of the current gyro interval).
    pub q_bi_gyro: Quat,
    /// The low part of q_BI: the attitude is the compensated pair q_bi + q_bi_lo
    /// ([`crate::quaternion::add_compensated`]), so that its rounding does not walk it.
    pub q_bi_lo: Quat,
    /// The low part of q_bi_gyro.
    pub q_bi_gyro_lo: Quat,
}

/// What the sensors put out at the end of a step (at most one sample each).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurements {
    /// Gyro rate sample, body axes, rad/s.
    pub gyro: Option<Vector3<f64>>,
    /// Measured q_SI of each head; `None` when the head had no sample or was gated.
    pub heads: [Option<Quat>; MAX_HEADS as usize],
}

/// Random-stream contexts of one run: the gyro and each star-tracker head.
#[derive(Clone, Copy, Debug)]
pub struct RunStreams {
    /// Gyro noise stream.
    pub gyro: StreamCtx,
    /// One stream per head.
    pub heads: [StreamCtx; MAX_HEADS as usize],
}

impl RunStreams {
    /// The streams of run `run` under campaign seed `seed`.
    pub fn new(seed: u64, run: u32) -> Self {
        Self {
            gyro: StreamCtx::new(seed, run, STREAM_GYRO),
            heads: std::array::from_fn(|h| StreamCtx::new(seed, run, STREAM_STR_HEAD0 + h as u32)),
        }
    }
}

/// Time of step k, s: k·dt (never accumulated, so no drift).
pub fn time_of(p: &InstanceParams, step: u32) -> f64 {
    f64::from(step) * p.dt_s
}

/// The state at t = 0: q_BI = q_BL ⊗ q_LI(0), ω_BI = ω_BL + A(q_BL) ω_LI (SPEC §2).
pub fn initial_state(p: &InstanceParams) -> TruthState {
    let q_bl = p.initial.q_bl.normalized();
    let q_bi = q_bl.mul(&p.orbit.q_li0);
    let w_bi = p.initial.rate_bl_rad_s + q_bl.rotate(&lvlh::omega_li(&p.orbit));
    TruthState {
        step: 0,
        q_bi,
        w_bi,
        gyro_bias: p.gyro.bias0_rad_s,
        q_bi_gyro: q_bi,
        q_bi_lo: ZERO,
        q_bi_gyro_lo: ZERO,
    }
}

/// The truth attitude and rate relative to LVLH at the state's time.
pub fn relative_to_lvlh(p: &InstanceParams, s: &TruthState) -> (Quat, Vector3<f64>) {
    let q_li = lvlh::q_li(&p.orbit, time_of(p, s.step));
    lvlh::body_relative_to_lvlh(&p.orbit, &q_li, &s.q_bi, &s.w_bi)
}

/// The control torque the controller commands at the state's time from the attitude and rate
/// it is fed (`feedback` = (q_BL, ω_BL) of an estimator, or `None` for the true state).
pub fn control_torque(
    p: &InstanceParams,
    s: &TruthState,
    feedback: Option<(Quat, Vector3<f64>)>,
) -> Vector3<f64> {
    let (q_bl, w_bl) = feedback.unwrap_or_else(|| relative_to_lvlh(p, s));
    control::pd_torque(&p.control, &q_bl, &w_bl)
}

/// Advance one step k → k+1 with the control torque held over it, then sample the sensors
/// that are due at k+1. Random draws are addressed by step k+1.
pub fn step(
    p: &InstanceParams,
    s: &mut TruthState,
    control_nm: &Vector3<f64>,
    rng: &RunStreams,
) -> Measurements {
    let t = time_of(p, s.step);
    let (q, q_lo, w) = dynamics::rk4_step(p, t, p.dt_s, &s.q_bi, &s.q_bi_lo, &s.w_bi, control_nm);
    s.q_bi = q;
    s.q_bi_lo = q_lo;
    s.w_bi = w;
    s.step += 1;
    let k = s.step;
    let t_new = time_of(p, k);
    let mut out = Measurements { gyro: None, heads: [None; MAX_HEADS as usize] };

    if k.is_multiple_of(p.gyro.period_steps) {
        let interval = f64::from(p.gyro.period_steps) * p.dt_s;
        let w_mean = gyro::mean_rate(&s.q_bi, &s.q_bi_lo, &s.q_bi_gyro, &s.q_bi_gyro_lo, interval);
        let (w_m, bias) = gyro::sample(&p.gyro, interval, &w_mean, &s.gyro_bias, &rng.gyro, k);
        s.gyro_bias = bias;
        s.q_bi_gyro = s.q_bi;
        s.q_bi_gyro_lo = s.q_bi_lo;
        out.gyro = Some(w_m);
    }

    let st = &p.star_tracker;
    if k.is_multiple_of(st.period_steps) {
        let rate = s.w_bi.norm();
        if star_tracker::available(st, rate) {
            for h in 0..st.n_heads as usize {
                out.heads[h] = Some(star_tracker::measure(
                    st,
                    &st.heads[h],
                    (&s.q_bi, &s.q_bi_lo),
                    rate,
                    t_new,
                    &rng.heads[h],
                    k,
                ));
            }
        }
    }
    out
}
