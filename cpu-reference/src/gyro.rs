//! Rate-integrating gyro triad (SPEC §3, eq 3.63–3.66). Twin: `shaders/shader/shared/gyro.wgsl`.

use crate::params::GyroParams;
use crate::quaternion::{Quat, relative_rotation};
use crate::rng::StreamCtx;
use nalgebra::Vector3;

/// Mean body rate over a sample interval from the attitude change the truth integrator made:
/// ω̄ = rotvec(q_BI(t_k+1) ⊗ q_BI(t_k)⁻¹) / Δt, what a rate-integrating gyro reports (SPEC §3),
/// the rotation taken from the difference of the two compensated attitudes
/// ([`relative_rotation`]): in f32 the plain product's ulp-sized error is 3e-7 rad/s during a
/// slew, a third of the ARW's 1σ per sample. Returned as the two parts of
/// [`Quat::rotvec_parts`] (ω̄ = sum), each over Δt, so that [`sample`] adds the small one to the
/// noise before the large one.
pub fn mean_rate(
    q_now: &Quat,
    q_now_lo: &Quat,
    q_prev: &Quat,
    q_prev_lo: &Quat,
    interval_s: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let (main, small) = relative_rotation(q_now, q_now_lo, q_prev, q_prev_lo).rotvec_parts();
    (main / interval_s, small / interval_s)
}

/// One gyro sample (eq 3.64–3.66 with SPEC §3's corrections), drawing 6 normals from the gyro
/// stream at `step`: N1 from block 0, N2 from block 1.
///
/// `ω_m = (I + diag(k_sf)) ω̄ + ½(β_k+1 + β_k) + √(σv²/Δt + σu²Δt/12) N1`,
/// `β_k+1 = β_k + σu √Δt N2`. Returns (ω_m, β_k+1).
pub fn sample(
    p: &GyroParams,
    interval_s: f64,
    mean_rate: &(Vector3<f64>, Vector3<f64>),
    bias: &Vector3<f64>,
    rng: &StreamCtx,
    step: u32,
) -> (Vector3<f64>, Vector3<f64>) {
    let n1 = rng.normals4(step, 0);
    let n2 = rng.normals4(step, 1);
    let n1 = Vector3::new(n1[0], n1[1], n1[2]);
    let n2 = Vector3::new(n2[0], n2[1], n2[2]);
    let bias_next = bias + n2 * (p.sigma_u * interval_s.sqrt());
    let white = (p.sigma_v * p.sigma_v / interval_s + p.sigma_u * p.sigma_u * interval_s / 12.0).sqrt();
    // ω̄'s large part last: the sum of the small terms carries the noise, so the final rounding
    // varies from sample to sample (mean_rate).
    let (main, small) = mean_rate;
    let w = main + small;
    let rest = small + p.scale_factor.component_mul(&w) + 0.5 * (bias_next + bias) + n1 * white;
    (main + rest, bias_next)
}
