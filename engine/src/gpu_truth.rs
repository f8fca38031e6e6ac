//! Host side of the `truth` stage: `#[repr(C)]` twins of the WGSL structs in
//! `shaders/shader/shared/params.wgsl` and `truth.wgsl`, their construction from the reference's
//! [`InstanceParams`], and a runner that advances instances in chunks of steps.

use crate::gpu::{GpuContext, GpuError};
use attmc_reference::constants::MAX_HEADS;
use attmc_reference::params::InstanceParams;
use attmc_reference::truth::{self, TruthState};
use attmc_reference::{Quat, nalgebra::Vector3};
use attmc_shaders::{Precision, TRUTH};
use bytemuck::{Pod, Zeroable};

/// A shader real on the host: f32 or f64.
pub trait Real: Pod + Copy + Default + std::fmt::Debug + PartialEq {
    /// From f64 (rounded to nearest for f32).
    fn from_f64(v: f64) -> Self;
    /// To f64 (exact).
    fn to_f64(self) -> f64;
    /// The matching shader precision.
    const PRECISION: Precision;
}

impl Real for f32 {
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    const PRECISION: Precision = Precision::F32;
}

impl Real for f64 {
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    const PRECISION: Precision = Precision::F64;
}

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
}

/// `Pod` for host twins generic over the shader real. Only for `#[repr(C)]` structs whose fields
/// are all `R` (f32 or f64), arrays of it, or other such structs: no padding, every bit pattern
/// valid (bytemuck's derive cannot see through the generic).
macro_rules! real_pod {
    ($($t:ident),* $(,)?) => {$(
        // SAFETY: see the macro's contract above; checked per struct by the layout tests.
        unsafe impl<R: Real> Zeroable for $t<R> {}
        // SAFETY: as above.
        unsafe impl<R: Real> Pod for $t<R> {}
    )*};
}
pub(crate) use real_pod;

real_pod!(HeadGpu, TruthParamsGpu, TruthStateGpu);

/// Twin of WGSL `TruthStepUniform`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TruthStepUniform {
    /// Seed (lo, hi).
    pub key: [u32; 2],
    /// Run index of instance 0.
    pub run_base: u32,
    /// Step at the start of the dispatch.
    pub step0: u32,
    /// Steps in this dispatch.
    pub n_steps: u32,
    /// Instances.
    pub count: u32,
    /// Non-zero: write the trace.
    pub trace: u32,
    /// First step of the steady-state window, whose steps the pipeline stage folds into the
    /// run accumulators ([`NO_WINDOW`]: none; the truth stage ignores it).
    pub window_start: u32,
}

/// `TruthStepUniform::window_start` for dispatches that accumulate nothing.
pub const NO_WINDOW: u32 = u32::MAX;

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
        }
    }

    /// To a reference state at step `step`.
    pub fn to_state(&self, step: u32) -> TruthState {
        let f = |a: &[R]| a.iter().map(|x| x.to_f64()).collect::<Vec<f64>>();
        let q = f(&self.q_bi);
        let w = f(&self.w_bi);
        let b = f(&self.gyro_bias);
        let g = f(&self.q_bi_gyro);
        TruthState {
            step,
            q_bi: Quat([q[0], q[1], q[2], q[3]]),
            w_bi: Vector3::new(w[0], w[1], w[2]),
            gyro_bias: Vector3::new(b[0], b[1], b[2]),
            q_bi_gyro: Quat([g[0], g[1], g[2], g[3]]),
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

/// How a stepping stage is dispatched: results never depend on `chunk` or `workgroup_size`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dispatch {
    /// Steps to advance.
    pub steps: u32,
    /// Steps per dispatch (capped on llvmpipe for the pipeline stage).
    pub chunk: u32,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
}

impl Dispatch {
    /// `steps` steps, `chunk` per dispatch, the default workgroup size.
    pub fn new(steps: u32, chunk: u32) -> Self {
        Self { steps, chunk, workgroup_size: crate::gpu::DEFAULT_WORKGROUP_SIZE }
    }
}

/// Where one dispatch of a stepping stage starts and how far it goes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chunk {
    pub seed: u64,
    /// Run index of instance 0.
    pub run_base: u32,
    pub step0: u32,
    pub n_steps: u32,
    pub workgroup_size: u32,
    /// Write the per-step trace.
    pub trace: bool,
    /// First step of the steady window ([`NO_WINDOW`]: none).
    pub window_start: u32,
}

/// One dispatch of a stepping stage over `n` instances: binding 0 the [`TruthStepUniform`],
/// then `buffers` in order, then `trace`.
pub(crate) fn dispatch_chunk(
    gpu: &GpuContext,
    pipeline: &wgpu::ComputePipeline,
    buffers: &[&wgpu::Buffer],
    trace: &wgpu::Buffer,
    n: usize,
    c: &Chunk,
) {
    let u = TruthStepUniform {
        key: attmc_reference::rng::seed_key(c.seed),
        run_base: c.run_base,
        step0: c.step0,
        n_steps: c.n_steps,
        count: n as u32,
        trace: u32::from(c.trace),
        window_start: c.window_start,
    };
    let ubuf = gpu.uniform("step.uniform", bytemuck::bytes_of(&u));
    let mut entries = vec![(0, &ubuf)];
    entries.extend(buffers.iter().enumerate().map(|(k, b)| (k as u32 + 1, *b)));
    entries.push((buffers.len() as u32 + 1, trace));
    let bind = gpu.bind(pipeline, &entries);
    gpu.dispatch_1d_wg(pipeline, &bind, n as u32, c.workgroup_size);
}

/// Dispatch a stepping stage (truth or pipeline) over `steps` steps, `chunk` per dispatch.
/// Binding 0 is the per-dispatch [`TruthStepUniform`], then `buffers` in order, then the trace
/// buffer; returns the trace (per instance, per step, `trace_width` reals, widened to f64) when
/// `trace` is set.
#[allow(clippy::too_many_arguments)]
pub(crate) fn dispatch_steps<R: Real>(
    gpu: &GpuContext,
    pipeline: &wgpu::ComputePipeline,
    buffers: &[&wgpu::Buffer],
    n: usize,
    seed: u64,
    run_base: u32,
    d: &Dispatch,
    trace_width: usize,
    trace: bool,
) -> Result<Vec<f64>, GpuError> {
    let steps = d.steps;
    let chunk = d.chunk.max(1).min(steps.max(1));
    let trace_len = if trace { n * chunk as usize * trace_width } else { 1 };
    let trace_buf = gpu.storage("trace", (trace_len * std::mem::size_of::<R>()) as u64);
    let mut out = if trace { vec![0.0; n * steps as usize * trace_width] } else { Vec::new() };
    let mut step0 = 0;
    while step0 < steps {
        let n_steps = chunk.min(steps - step0);
        let at = Chunk {
            seed,
            run_base,
            step0,
            n_steps,
            workgroup_size: d.workgroup_size,
            trace,
            window_start: NO_WINDOW,
        };
        dispatch_chunk(gpu, pipeline, buffers, &trace_buf, n, &at);
        if trace {
            let bytes =
                gpu.read(&trace_buf, (n * n_steps as usize * trace_width * std::mem::size_of::<R>()) as u64)?;
            let vals: &[R] = bytemuck::cast_slice(&bytes);
            for i in 0..n {
                for j in 0..n_steps as usize {
                    let src = (i * n_steps as usize + j) * trace_width;
                    let dst = (i * steps as usize + step0 as usize + j) * trace_width;
                    for k in 0..trace_width {
                        out[dst + k] = vals[src + k].to_f64();
                    }
                }
            }
        }
        step0 += n_steps;
    }
    gpu.wait()?;
    Ok(out)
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
        &[&params_buf, &states_buf],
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
            [q_bi, w_bi, gyro_bias, q_bi_gyro]
        );
        check_layout!(
            TRUTH,
            TruthStateGpu<f64>,
            "TruthStateGpu",
            Precision::F64,
            [q_bi, w_bi, gyro_bias, q_bi_gyro]
        );
        for p in [Precision::F32, Precision::F64] {
            check_layout!(
                TRUTH,
                TruthStepUniform,
                "TruthStepUniform",
                p,
                [key, run_base, step0, n_steps, count, trace, window_start]
            );
        }
    }
}
