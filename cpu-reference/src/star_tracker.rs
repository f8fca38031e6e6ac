//! Star-tracker heads (SPEC §3, eq 3.61, Tables 3.1–3.2). Twin: `shaders/shader/shared/star_tracker.wgsl`.

use crate::mathfn;
use crate::params::{HeadParams, StarTrackerParams};
use crate::quaternion::{self, Quat};
use crate::rng::StreamCtx;
use nalgebra::Vector3;

/// High-frequency noise 1σ per sensor axis at body rate `rate` (rad/s): Table 3.2 interpolated
/// linearly in the rate between the breakpoints, clamped outside them.
pub fn noise_sigma(st: &StarTrackerParams, head: &HeadParams, rate_rad_s: f64) -> Vector3<f64> {
    let r = &st.noise_rates_rad_s;
    let mut out = Vector3::zeros();
    for axis in 0..3 {
        let s = &head.noise_sigma_rad[axis];
        out[axis] = if rate_rad_s <= r[0] {
            s[0]
        } else if rate_rad_s >= r[3] {
            s[3]
        } else {
            // Exactly one interval holds the rate.
            let mut v = s[3];
            for i in 0..3 {
                if rate_rad_s >= r[i] && rate_rad_s < r[i + 1] {
                    let f = (rate_rad_s - r[i]) / (r[i + 1] - r[i]);
                    v = s[i] + f * (s[i + 1] - s[i]);
                }
            }
            v
        };
    }
    out
}

/// The low-frequency error rotation vector at time t: per axis A sin(ω t + φ) (Table 3.1).
pub fn low_frequency_error(st: &StarTrackerParams, head: &HeadParams, t_s: f64) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    for axis in 0..3 {
        let (s, _) = mathfn::sincos(st.lf_omega_rad_s * t_s + head.lf_phase_rad[axis]);
        v[axis] = head.lf_amplitude_rad[axis] * s;
    }
    v
}

/// Whether the heads give an output at body rate `rate` (Normal Mode gate, SPEC §3).
pub fn available(st: &StarTrackerParams, rate_rad_s: f64) -> bool {
    st.max_rate_rad_s.is_none_or(|m| rate_rad_s <= m)
}

/// The head's measured q_SI (eq 3.61):
/// `δq_noise ⊗ δq_lf ⊗ δq_bias ⊗ δq_mis ⊗ q_S0←B ⊗ q_BI`, drawing 3 normals from block 0 of the
/// head's stream at `step`. Formed as D ⊗ (q_S0←B ⊗ q_BI): the small rotations composed near
/// the identity ([`quaternion::near_mul`]), q_S0←B ⊗ q_BI a Dot2 pair ([`Quat::mul_dot2`]) over
/// the truth's whole attitude (`q_bi`'s pair hi + lo, the compensated pair of
/// `dynamics::rk4_step`), the sum rounded once. In f32 the plain chain's roundings stay put
/// from step to step, a sensor bias of milliarcseconds per head that the MEKF's NEES spread
/// responds to (docs/validation.md).
pub fn measure(
    st: &StarTrackerParams,
    head: &HeadParams,
    (q_bi, q_bi_lo): (&Quat, &Quat),
    rate_rad_s: f64,
    t_s: f64,
    rng: &StreamCtx,
    step: u32,
) -> Quat {
    let n = rng.normals4(step, 0);
    let sigma = noise_sigma(st, head, rate_rad_s);
    let noise = Vector3::new(n[0], n[1], n[2]).component_mul(&sigma);
    let q_noise = Quat::from_rotvec(&noise);
    let q_lf = Quat::from_rotvec(&low_frequency_error(st, head, t_s));
    let near = |q: &Quat| quaternion::near_identity(q);
    let d = quaternion::near_mul(
        &quaternion::near_mul(&quaternion::near_mul(&near(&q_noise), &near(&q_lf)), &near(&head.q_bias)),
        &near(&head.q_mis),
    );
    let (hi, lo) = head.q_s0b.mul_dot2(q_bi);
    let lo_bi = head.q_s0b.mul(q_bi_lo);
    let corr = Quat([-d[0], d[1], d[2], d[3]]).mul(&hi);
    Quat(std::array::from_fn(|i| hi.0[i] + ((lo.0[i] + lo_bi.0[i]) + corr.0[i])))
}
