//! Host side of the `truth` stage: `#[repr(C)]` twins of the WGSL structs in
//! `shaders/shader/shared/params.wgsl` and `truth.wgsl`, their construction from the reference's
//! [`InstanceParams`], and a runner that advances instances in chunks of steps.

use super::bindings;
use super::dispatch::{Dispatch, dispatch_steps};
use super::real::real_pod;
use super::{GpuContext, GpuError, Real};
use attmc_reference::constants::MAX_HEADS;
use attmc_reference::params::InstanceParams;
use attmc_reference::truth::{self, TruthState};
use attmc_reference::{Quat, nalgebra::Vector3};
use attmc_shaders::TRUTH;

/// Twin of WGSL `HeadGpu`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HeadGpu<R> {
    /// Nominal mount.
    pub q_s0b: [R; 4],
    /// Misalignment.
    pub q_mis: [R; 4],
    /// Bias.
    pub q_bias: [R; 4],
    /// Low-frequency amplitude per axis, rad.
    pub lf_amplitude: [R; 3],
    /// Low-frequency phase per axis, rad.
    pub lf_phase: [R; 3],
    /// Noise 1σ, rows X, Y, Z × 4 breakpoints, rad.
    pub noise_sigma: [R; 12],
}

/// Twin of WGSL `TruthParamsGpu`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TruthParamsGpu<R> {
    /// Step, s.
    pub dt: R,
    /// Orbital rate, rad/s.
    pub omega0: R,
    /// q_LI(0).
    pub q_li0: [R; 4],
    /// Inertia, row-major.
    pub inertia: [R; 9],
    /// Inverse inertia, row-major.
    pub inertia_inv: [R; 9],
    /// Gravity-gradient multiplier.
    pub gg_scale: R,
    /// Drag force, N.
    pub drag_force: R,
    /// Drag centre of pressure, m.
    pub drag_cp: [R; 3],
    /// SRP force, N.
    pub srp_force: R,
    /// SRP centre of pressure, m.
    pub srp_cp: [R; 3],
    /// Sun direction in ECI.
    pub sun_eci: [R; 3],
    /// Field magnitude, T.
    pub mag_field: R,
    /// Residual dipole, A m².
    pub mag_dipole: [R; 3],
    /// Kp.
    pub kp: [R; 3],
    /// Kd.
    pub kd: [R; 3],
    /// Desired attitude.
    pub q_des: [R; 4],
    /// Torque limits, N m.
    pub saturation: [R; 3],
    /// 1 = saturate.
    pub saturate: R,
    /// Steps per gyro sample.
    pub gyro_period_steps: R,
    /// σv.
    pub sigma_v: R,
    /// σu.
    pub sigma_u: R,
    /// Scale factors.
    pub scale_factor: [R; 3],
    /// Steps per star-tracker sample.
    pub str_period_steps: R,
    /// Heads in use.
    pub n_heads: R,
    /// Gate, rad/s; negative = off.
    pub max_rate: R,
    /// Low-frequency angular rate, rad/s.
    pub lf_omega: R,
    /// Noise breakpoints, rad/s.
    pub noise_rates: [R; 4],
    /// Heads.
    pub heads: [HeadGpu<R>; MAX_HEADS as usize],
    /// 1.0, read at run time: `real_hold` (shaders/src/lib.rs) combines each intermediate of the
    /// error-free transformations with it (f32: a zero derived from its bits, OR'd in; f64: a
    /// multiply), so that no shader compiler folds them algebraically (`two_sum4` in mathfn.wgsl).
    pub unit: R,
}

/// Twin of WGSL `TruthStateGpu`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TruthStateGpu<R> {
    /// q_BI.
    pub q_bi: [R; 4],
    /// ω_BI, rad/s.
    pub w_bi: [R; 3],
    /// Gyro bias, rad/s.
    pub gyro_bias: [R; 3],
    /// q_BI at the last gyro sample.
    pub q_bi_gyro: [R; 4],
    /// Low parts of q_BI and of q_BI at the last gyro sample (the attitude is a compensated pair).
    pub q_bi_lo: [R; 4],
    /// See `q_bi_lo`.
    pub q_bi_gyro_lo: [R; 4],
}

real_pod!(HeadGpu, TruthParamsGpu, TruthStateGpu);

/// Reals per instance-step in the truth stage's trace (a shared constant).
pub const TRACE_WIDTH: usize = attmc_reference::constants::TRACE_WIDTH as usize;

fn r<R: Real>(v: f64) -> R {
    R::from_f64(v)
}
fn arr<R: Real, const N: usize>(v: [f64; N]) -> [R; N] {
    v.map(R::from_f64)
}
fn v3<R: Real>(v: &Vector3<f64>) -> [R; 3] {
    arr([v.x, v.y, v.z])
}
fn q4<R: Real>(q: &Quat) -> [R; 4] {
    arr(q.0)
}

impl<R: Real> TruthParamsGpu<R> {
    /// The GPU parameters of one instance.
    pub fn new(p: &InstanceParams) -> Self {
        let m9 = |m: &attmc_reference::nalgebra::Matrix3<f64>| -> [R; 9] {
            std::array::from_fn(|k| R::from_f64(m[(k / 3, k % 3)]))
        };
        let st = &p.star_tracker;
        let heads = std::array::from_fn(|h| {
            let hd = &st.heads[h];
            HeadGpu {
                q_s0b: q4(&hd.q_s0b),
                q_mis: q4(&hd.q_mis),
                q_bias: q4(&hd.q_bias),
                lf_amplitude: v3(&hd.lf_amplitude_rad),
                lf_phase: v3(&hd.lf_phase_rad),
                noise_sigma: std::array::from_fn(|k| R::from_f64(hd.noise_sigma_rad[k / 4][k % 4])),
            }
        });
        let t = &p.torques;
        let c = &p.control;
        Self {
            dt: r(p.dt_s),
            omega0: r(p.orbit.omega0_rad_s),
            q_li0: q4(&p.orbit.q_li0),
            inertia: m9(&p.body.inertia),
            inertia_inv: m9(&p.body.inertia_inv),
            gg_scale: r(t.gravity_gradient_scale),
            drag_force: r(t.drag_force_n),
            drag_cp: v3(&t.drag_cp_m),
            srp_force: r(t.srp_force_n),
            srp_cp: v3(&t.srp_cp_m),
            sun_eci: v3(&t.sun_eci),
            mag_field: r(t.mag_field_t),
            mag_dipole: v3(&t.mag_dipole_am2),
            kp: v3(&c.kp),
            kd: v3(&c.kd),
            q_des: q4(&c.q_des),
            saturation: v3(&c.saturation_nm),
            saturate: r(if c.saturate { 1.0 } else { 0.0 }),
            gyro_period_steps: r(f64::from(p.gyro.period_steps)),
            sigma_v: r(p.gyro.sigma_v),
            sigma_u: r(p.gyro.sigma_u),
            scale_factor: v3(&p.gyro.scale_factor),
            str_period_steps: r(f64::from(st.period_steps)),
            n_heads: r(f64::from(st.n_heads)),
            max_rate: r(st.max_rate_rad_s.unwrap_or(-1.0)),
            lf_omega: r(st.lf_omega_rad_s),
            noise_rates: arr(st.noise_rates_rad_s),
            heads,
            unit: r(1.0),
        }
    }
}

impl<R: Real> TruthStateGpu<R> {
    /// From a reference state.
    pub fn new(s: &TruthState) -> Self {
        Self {
            q_bi: q4(&s.q_bi),
            w_bi: v3(&s.w_bi),
            gyro_bias: v3(&s.gyro_bias),
            q_bi_gyro: q4(&s.q_bi_gyro),
            q_bi_lo: q4(&s.q_bi_lo),
            q_bi_gyro_lo: q4(&s.q_bi_gyro_lo),
        }
    }

    /// To a reference state at step `step`.
    pub fn to_state(&self, step: u32) -> TruthState {
        let f = |a: &[R]| a.iter().map(|x| x.to_f64()).collect::<Vec<f64>>();
        let q = f(&self.q_bi);
        let w = f(&self.w_bi);
        let b = f(&self.gyro_bias);
        let g = f(&self.q_bi_gyro);
        let ql = f(&self.q_bi_lo);
        let gl = f(&self.q_bi_gyro_lo);
        TruthState {
            step,
            q_bi: Quat([q[0], q[1], q[2], q[3]]),
            w_bi: Vector3::new(w[0], w[1], w[2]),
            gyro_bias: Vector3::new(b[0], b[1], b[2]),
            q_bi_gyro: Quat([g[0], g[1], g[2], g[3]]),
            q_bi_lo: Quat([ql[0], ql[1], ql[2], ql[3]]),
            q_bi_gyro_lo: Quat([gl[0], gl[1], gl[2], gl[3]]),
        }
    }
}

/// What a truth run on the GPU returns.
pub struct TruthRun {
    /// Final states.
    pub states: Vec<TruthState>,
    /// Per instance, per step, TRACE_WIDTH reals (widened to f64); empty unless traced.
    pub trace: Vec<f64>,
}

/// Advance `params.len()` instances (runs run_base..) from their initial state as `d` says, on
/// the GPU at precision `R`.
pub fn run_truth<R: Real>(
    gpu: &GpuContext,
    params: &[InstanceParams],
    seed: u64,
    run_base: u32,
    d: Dispatch,
    trace: bool,
) -> Result<TruthRun, GpuError> {
    let pipeline = gpu.pipeline_wg(&TRUTH, R::PRECISION, d.workgroup_size)?;
    let gp: Vec<TruthParamsGpu<R>> = params.iter().map(TruthParamsGpu::new).collect();
    let gs: Vec<TruthStateGpu<R>> =
        params.iter().map(|p| TruthStateGpu::new(&truth::initial_state(p))).collect();
    let params_buf = gpu.storage_init("truth.params", bytemuck::cast_slice(&gp));
    let states_buf = gpu.storage_init("truth.states", bytemuck::cast_slice(&gs));
    let trace = dispatch_steps::<R>(
        gpu,
        &pipeline,
        &[(bindings::truth::params, &params_buf), (bindings::truth::states, &states_buf)],
        bindings::truth::trace,
        params.len(),
        seed,
        run_base,
        &d,
        TRACE_WIDTH,
        trace,
    )?;
    let bytes = gpu.read(&states_buf, std::mem::size_of_val(gs.as_slice()) as u64)?;
    let states =
        bytemuck::cast_slice::<u8, TruthStateGpu<R>>(&bytes).iter().map(|s| s.to_state(d.steps)).collect();
    Ok(TruthRun { states, trace })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::dispatch::TruthStepUniform;
    use attmc_shaders::Precision;

    #[test]
    fn host_structs_match_their_wgsl_twins() {
        check_layout!(
            TRUTH,
            HeadGpu<f32>,
            "HeadGpu",
            Precision::F32,
            [q_s0b, q_mis, q_bias, lf_amplitude, lf_phase, noise_sigma]
        );
        check_layout!(
            TRUTH,
            HeadGpu<f64>,
            "HeadGpu",
            Precision::F64,
            [q_s0b, q_mis, q_bias, lf_amplitude, lf_phase, noise_sigma]
        );
        macro_rules! params {
            ($r:ty, $p:expr) => {
                check_layout!(
                    TRUTH,
                    TruthParamsGpu<$r>,
                    "TruthParamsGpu",
                    $p,
                    [
                        dt,
                        omega0,
                        q_li0,
                        inertia,
                        inertia_inv,
                        gg_scale,
                        drag_force,
                        drag_cp,
                        srp_force,
                        srp_cp,
                        sun_eci,
                        mag_field,
                        mag_dipole,
                        kp,
                        kd,
                        q_des,
                        saturation,
                        saturate,
                        gyro_period_steps,
                        sigma_v,
                        sigma_u,
                        scale_factor,
                        str_period_steps,
                        n_heads,
                        max_rate,
                        lf_omega,
                        noise_rates,
                        heads,
                        unit,
                    ]
                )
            };
        }
        params!(f32, Precision::F32);
        params!(f64, Precision::F64);
        check_layout!(
            TRUTH,
            TruthStateGpu<f32>,
            "TruthStateGpu",
            Precision::F32,
            [q_bi, w_bi, gyro_bias, q_bi_gyro, q_bi_lo, q_bi_gyro_lo]
        );
        check_layout!(
            TRUTH,
            TruthStateGpu<f64>,
            "TruthStateGpu",
            Precision::F64,
            [q_bi, w_bi, gyro_bias, q_bi_gyro, q_bi_lo, q_bi_gyro_lo]
        );
        for p in [Precision::F32, Precision::F64] {
            check_layout!(
                TRUTH,
                TruthStepUniform,
                "TruthStepUniform",
                p,
                [key, run_base, step0, n_steps, count, trace, window_start, feedback, pad]
            );
        }
    }
}
