//! Host side of the `pipeline` stage (truth, sensors and the estimators a campaign runs):
//! `#[repr(C)]` twins of the WGSL estimator structs, their construction from the reference, the
//! estimator variant a stage is composed for, and a runner.

use super::bindings;
use super::dispatch::{Chunk, Dispatch, NO_WINDOW, dispatch_chunk};
use super::real::real_pod;
use super::run_acc::RunAccGpu;
use super::truth::{TruthParamsGpu, TruthStateGpu};
use super::{GpuContext, GpuError, KernelQueue, Real};
use attmc_reference::bank::{self as bank_ix, Bank, EstimatorSet};
use attmc_reference::constants::{MEKF_P_LEN, mekf_p_index};
use attmc_reference::mekf::{CALIBRATED_HEADS, LF0, Mekf, N};
use attmc_reference::params::{FilterTuning, InstanceParams};
use attmc_reference::truth;
use attmc_shaders::PIPELINE;

/// Twin of WGSL `EstimatorParamsGpu`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimatorParamsGpu<R> {
    /// Initial q_BL of KF, EKF, SMO.
    pub initial_q_bl: [R; 4],
    /// Initial rate.
    pub initial_rate: [R; 3],
    /// KF tuning: p0, q_quat, q_rate, r_gyro, r_quat.
    pub kf: [R; 5],
    /// EKF tuning.
    pub ekf: [R; 5],
    /// SMO H.
    pub smo_luenberger: [R; 7],
    /// SMO K.
    pub smo_switching: [R; 7],
    /// SMO φ.
    pub smo_boundary_layer: R,
    /// SMO sub-steps.
    pub smo_substeps: R,
    /// MEKF attitude prior σ, rad.
    pub mekf_p0_attitude: R,
    /// MEKF bias prior σ, rad/s.
    pub mekf_p0_bias: R,
    /// MEKF scale-factor prior σ.
    pub mekf_p0_scale: R,
    /// MEKF misalignment prior σ per head, rad.
    pub mekf_p0_mis: [R; 3],
    /// MEKF misalignment random-walk density.
    pub mekf_q_mis: R,
    /// Low-frequency variance, head-major.
    pub mekf_lf_variance: [R; 9],
}

/// Twin of WGSL `Filter7Gpu`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filter7Gpu<R> {
    /// [q; ω].
    pub x: [R; 7],
    /// Covariance, row-major.
    pub p: [R; 49],
}

/// Twin of WGSL `SmoGpu`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SmoGpu<R> {
    /// Rate.
    pub w: [R; 3],
    /// q_BL.
    pub q: [R; 4],
}

/// Twin of WGSL `MekfGpu`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MekfGpu<R> {
    /// 1 once initialised.
    pub initialised: R,
    /// q̂_BI, high part.
    pub q: [R; 4],
    /// q̂_BI, low part.
    pub q_lo: [R; 4],
    /// Bias.
    pub bias: [R; 3],
    /// Scale factors.
    pub scale: [R; 3],
    /// Misalignments, head-major.
    pub mis: [R; 6],
    /// Oscillator a, head-major.
    pub lf_a: [R; 6],
    /// Oscillator b, head-major.
    pub lf_b: [R; 6],
    /// Bias, low part.
    pub bias_lo: [R; 3],
    /// Scale factors, low part.
    pub scale_lo: [R; 3],
    /// Misalignments, low part.
    pub mis_lo: [R; 6],
    /// Oscillator a, low part.
    pub lf_a_lo: [R; 6],
    /// Oscillator b, low part.
    pub lf_b_lo: [R; 6],
    /// Last corrected rate.
    pub w: [R; 3],
    /// Covariance, high part: the upper triangle of the symmetric 27×27 P packed by rows
    /// (`constants::mekf_p_index`).
    pub p: [R; MEKF_P_LEN as usize],
    /// Covariance, low part (P = p + p_lo), packed as `p`.
    pub p_lo: [R; MEKF_P_LEN as usize],
}

real_pod!(EstimatorParamsGpu, Filter7Gpu, SmoGpu, MekfGpu);

/// Reals per instance-step in the pipeline trace (a shared constant).
pub const PIPELINE_TRACE_WIDTH: usize = attmc_reference::constants::PIPELINE_TRACE_WIDTH as usize;

fn tuning<R: Real>(t: &FilterTuning) -> [R; 5] {
    [t.p0, t.q_quat, t.q_rate, t.r_gyro, t.r_quat].map(R::from_f64)
}

impl<R: Real> EstimatorParamsGpu<R> {
    /// From an instance's estimator settings.
    pub fn new(p: &InstanceParams) -> Self {
        let e = &p.estimators;
        let m = &e.mekf;
        Self {
            initial_q_bl: e.initial_q_bl.normalized().0.map(R::from_f64),
            initial_rate: [e.initial_rate_rad_s.x, e.initial_rate_rad_s.y, e.initial_rate_rad_s.z]
                .map(R::from_f64),
            kf: tuning(&e.kf),
            ekf: tuning(&e.ekf),
            smo_luenberger: e.smo.luenberger.map(R::from_f64),
            smo_switching: e.smo.switching.map(R::from_f64),
            smo_boundary_layer: R::from_f64(e.smo.boundary_layer),
            smo_substeps: R::from_f64(f64::from(e.smo_substeps)),
            mekf_p0_attitude: R::from_f64(m.p0_attitude_rad),
            mekf_p0_bias: R::from_f64(m.p0_bias_rad_s),
            mekf_p0_scale: R::from_f64(m.p0_scale_factor),
            mekf_p0_mis: m.p0_misalignment_rad.map(R::from_f64),
            mekf_q_mis: R::from_f64(m.q_misalignment),
            mekf_lf_variance: std::array::from_fn(|k| R::from_f64(m.lf_variance[k / 3][k % 3])),
        }
    }
}

fn filter7<R: Real>(f: &attmc_reference::ekf::Filter7) -> Filter7Gpu<R> {
    Filter7Gpu {
        x: std::array::from_fn(|i| R::from_f64(f.x[i])),
        p: std::array::from_fn(|k| R::from_f64(f.p[(k / 7, k % 7)])),
    }
}

fn mekf<R: Real>(m: &Mekf) -> MekfGpu<R> {
    let r = R::from_f64;
    MekfGpu {
        initialised: r(if m.initialised { 1.0 } else { 0.0 }),
        q: m.q.0.map(r),
        q_lo: m.q_lo.0.map(r),
        bias: [m.bias.x, m.bias.y, m.bias.z].map(r),
        scale: [m.scale.x, m.scale.y, m.scale.z].map(r),
        mis: std::array::from_fn(|k| r(m.mis[k / 3][k % 3])),
        lf_a: std::array::from_fn(|k| r(m.lf[k / 3].0[k % 3])),
        lf_b: std::array::from_fn(|k| r(m.lf[k / 3].1[k % 3])),
        bias_lo: [m.bias_lo.x, m.bias_lo.y, m.bias_lo.z].map(r),
        scale_lo: [m.scale_lo.x, m.scale_lo.y, m.scale_lo.z].map(r),
        mis_lo: std::array::from_fn(|k| r(m.mis_lo[k / 3][k % 3])),
        lf_a_lo: std::array::from_fn(|k| r(m.lf_lo[k / 3].0[k % 3])),
        lf_b_lo: std::array::from_fn(|k| r(m.lf_lo[k / 3].1[k % 3])),
        w: [m.w.x, m.w.y, m.w.z].map(r),
        p: packed(&m.p),
        p_lo: packed(&m.p_lo),
    }
}

/// The upper triangle of a symmetric 27×27 matrix, packed as `constants::mekf_p_index` says.
fn packed<R: Real>(a: &attmc_reference::nalgebra::SMatrix<f64, N, N>) -> [R; MEKF_P_LEN as usize] {
    let mut out = [R::from_f64(0.0); MEKF_P_LEN as usize];
    for i in 0..N {
        for j in i..N {
            out[mekf_p_index(i, j)] = R::from_f64(a[(i, j)]);
        }
    }
    out
}

const _: () = assert!(
    N == 27 && LF0 == 15 && CALIBRATED_HEADS == 2 && attmc_reference::constants::MAX_HEADS == 3,
    "mekf.wgsl's state offsets and per-head arrays (mis, lf_a, lf_b: 3 x MEKF_CAL_HEADS) are written for this layout"
);

/// Which estimators a `pipeline` or `run` stage is composed with and which one feeds the
/// controller (run.rs `RunSettings::estimators` and `feedback`): the estimators' names are the
/// defines selecting the WGSL blocks (shaders/src/lib.rs), a batch allocates only their
/// buffers, and the feedback is a uniform (`TruthStepUniform::feedback`), so that closing the
/// loop on another estimator compiles nothing new.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Variant {
    /// The estimators run.
    pub estimators: EstimatorSet,
    /// The estimator in the loop (`None`: the truth).
    pub feedback: Option<usize>,
}

impl Variant {
    /// All four estimators, the controller fed the truth.
    pub const FULL: Self = Self { estimators: EstimatorSet::ALL, feedback: None };

    /// The variant of a campaign's run settings.
    pub fn of(set: &attmc_reference::run::RunSettings) -> Self {
        Self { estimators: set.estimators, feedback: set.feedback }
    }

    /// The composition defines: the estimators' names.
    pub fn defines(&self) -> Vec<&'static str> {
        assert!(self.feedback.is_none_or(|f| self.estimators.has(f)), "the estimator in the loop is not run");
        self.estimators.names()
    }
}

/// The pipeline's outputs.
pub struct PipelineRun {
    /// Per instance, per step, PIPELINE_TRACE_WIDTH reals (f64); empty unless traced.
    pub trace: Vec<f64>,
}

/// One batch of instances in the `pipeline` stage: their device buffers, stepped a dispatch at
/// a time, with the estimator states readable between dispatches, and the run accumulators
/// that the steady-window steps and the `run` stage fill.
pub struct PipelineBatch<R> {
    n: usize,
    variant: Variant,
    params: wgpu::Buffer,
    est_params: wgpu::Buffer,
    states: wgpu::Buffer,
    /// KF at 2i, EKF at 2i + 1 (when either is run).
    filters: Option<wgpu::Buffer>,
    smos: Option<wgpu::Buffer>,
    mekfs: Option<wgpu::Buffer>,
    accs: wgpu::Buffer,
    trace: wgpu::Buffer,
    trace_steps: u32,
    _real: std::marker::PhantomData<R>,
}

impl<R: Real> PipelineBatch<R> {
    /// Upload the initial states of `params` for the full pipeline; traces of up to
    /// `trace_steps` steps per dispatch.
    pub fn new(gpu: &GpuContext, params: &[InstanceParams], trace_steps: u32) -> Self {
        Self::for_variant(gpu, params, trace_steps, Variant::FULL)
    }

    /// The same for the pipeline composed as `variant`: only its estimators' states are
    /// uploaded.
    pub fn for_variant(
        gpu: &GpuContext,
        params: &[InstanceParams],
        trace_steps: u32,
        variant: Variant,
    ) -> Self {
        let est = variant.estimators;
        let tp: Vec<TruthParamsGpu<R>> = params.iter().map(TruthParamsGpu::new).collect();
        let ep: Vec<EstimatorParamsGpu<R>> = params.iter().map(EstimatorParamsGpu::new).collect();
        let ts: Vec<TruthStateGpu<R>> =
            params.iter().map(|p| TruthStateGpu::new(&truth::initial_state(p))).collect();
        let banks: Vec<Bank> = params.iter().map(Bank::new).collect();
        let filters: Vec<Filter7Gpu<R>> = if est.has(bank_ix::KF) || est.has(bank_ix::EKF) {
            banks.iter().flat_map(|b| [filter7(&b.kf), filter7(&b.ekf)]).collect()
        } else {
            Vec::new()
        };
        let smos: Vec<SmoGpu<R>> = banks
            .iter()
            .filter(|_| est.has(bank_ix::SMO))
            .map(|b| SmoGpu {
                w: [b.smo.w.x, b.smo.w.y, b.smo.w.z].map(R::from_f64),
                q: b.smo.q.0.map(R::from_f64),
            })
            .collect();
        let mekfs: Vec<MekfGpu<R>> =
            banks.iter().filter(|_| est.has(bank_ix::MEKF)).map(|b| mekf(&b.mekf)).collect();
        let some = |label: &str, bytes: &[u8]| (!bytes.is_empty()).then(|| gpu.storage_init(label, bytes));
        let n = params.len();
        let trace_len = n * trace_steps.max(1) as usize * PIPELINE_TRACE_WIDTH * std::mem::size_of::<R>();
        Self {
            n,
            variant,
            params: gpu.storage_init("pipeline.params", bytemuck::cast_slice(&tp)),
            est_params: gpu.storage_init("pipeline.est_params", bytemuck::cast_slice(&ep)),
            states: gpu.storage_init("pipeline.states", bytemuck::cast_slice(&ts)),
            filters: some("pipeline.filters", bytemuck::cast_slice(&filters)),
            smos: some("pipeline.smos", bytemuck::cast_slice(&smos)),
            mekfs: some("pipeline.mekfs", bytemuck::cast_slice(&mekfs)),
            // Zero bits are RunAcc::default() (no estimate seen, nothing summed).
            accs: gpu.storage("pipeline.accs", (n * std::mem::size_of::<RunAccGpu<R>>()) as u64),
            trace: gpu.storage("pipeline.trace", trace_len as u64),
            trace_steps: trace_steps.max(1),
            _real: std::marker::PhantomData,
        }
    }

    /// Steps `step0 .. step0 + n_steps` in one dispatch, folding the steps at or after
    /// `window_start` ([`NO_WINDOW`]: none) into the run accumulators; with `trace`, returns
    /// the trace of those steps (per instance, per step, [`PIPELINE_TRACE_WIDTH`] reals,
    /// widened to f64).
    #[allow(clippy::too_many_arguments)]
    pub fn dispatch(
        &self,
        gpu: &GpuContext,
        pipeline: &wgpu::ComputePipeline,
        seed: u64,
        run_base: u32,
        step0: u32,
        n_steps: u32,
        workgroup_size: u32,
        trace: bool,
        window_start: u32,
    ) -> Result<Vec<f64>, GpuError> {
        assert!(!trace || n_steps <= self.trace_steps, "trace longer than its buffer");
        let mut q = KernelQueue::new(gpu);
        self.record(&mut q, pipeline, seed, run_base, step0, n_steps, workgroup_size, trace, window_start);
        q.submit();
        if !trace {
            return Ok(Vec::new());
        }
        let size = self.n * n_steps as usize * PIPELINE_TRACE_WIDTH * std::mem::size_of::<R>();
        let bytes = gpu.read(&self.trace, size as u64)?;
        Ok(bytemuck::cast_slice::<u8, R>(&bytes).iter().map(|v| v.to_f64()).collect())
    }

    /// Record the dispatch of [`PipelineBatch::dispatch`] into `q` without submitting it (a
    /// trace written this way is read back by the caller after submission).
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &self,
        q: &mut KernelQueue,
        pipeline: &wgpu::ComputePipeline,
        seed: u64,
        run_base: u32,
        step0: u32,
        n_steps: u32,
        workgroup_size: u32,
        trace: bool,
        window_start: u32,
    ) {
        let mut entries = self.buffers();
        entries.push((bindings::pipeline::trace, &self.trace));
        let feedback = self.variant.feedback;
        let at = Chunk { seed, run_base, step0, n_steps, workgroup_size, trace, window_start, feedback };
        dispatch_chunk(q, pipeline, &entries, self.n, &at);
    }

    /// The variant the batch holds the states of.
    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// Every per-instance buffer of the batch's variant at its `pipeline` stage binding (all
    /// but the constants and the trace), also for kernels that share them (the benchmarks' split
    /// kernels).
    pub fn buffers(&self) -> Vec<(u32, &wgpu::Buffer)> {
        use bindings::pipeline as b;
        let mut v =
            vec![(b::params, &self.params), (b::est_params, &self.est_params), (b::states, &self.states)];
        v.extend(self.filters.iter().map(|f| (b::filters, f)));
        v.extend(self.smos.iter().map(|f| (b::smos, f)));
        v.extend(self.mekfs.iter().map(|f| (b::mekfs, f)));
        v.push((b::accs, &self.accs));
        v
    }

    /// The buffers the `run` stage reads and writes, at its bindings.
    pub fn run_stage_buffers(&self) -> Vec<(u32, &wgpu::Buffer)> {
        use bindings::run as b;
        let mut v = vec![(b::params, &self.params), (b::states, &self.states)];
        v.extend(self.filters.iter().map(|f| (b::filters, f)));
        v.extend(self.smos.iter().map(|f| (b::smos, f)));
        v.extend(self.mekfs.iter().map(|f| (b::mekfs, f)));
        v.push((b::accs, &self.accs));
        v
    }

    /// The run accumulators of every instance.
    pub fn read_accs(&self, gpu: &GpuContext) -> Result<Vec<RunAccGpu<R>>, GpuError> {
        let size = self.n * std::mem::size_of::<RunAccGpu<R>>();
        Ok(bytemuck::pod_collect_to_vec(&gpu.read(&self.accs, size as u64)?))
    }

    /// The estimator bank of every instance as the reference types (widened to f64); the
    /// estimators the variant does not run hold their initial state (`Bank::new` of `params`,
    /// the parameters the batch was made from).
    pub fn read_banks(&self, gpu: &GpuContext, params: &[InstanceParams]) -> Result<Vec<Bank>, GpuError> {
        assert_eq!(params.len(), self.n, "the batch's parameters");
        let read = |b: &Option<wgpu::Buffer>, size: usize| -> Result<Option<Vec<u8>>, GpuError> {
            b.as_ref().map(|b| gpu.read(b, size as u64)).transpose()
        };
        let filters: Option<Vec<Filter7Gpu<R>>> =
            read(&self.filters, 2 * self.n * std::mem::size_of::<Filter7Gpu<R>>())?
                .map(|b| bytemuck::pod_collect_to_vec(&b));
        let smos: Option<Vec<SmoGpu<R>>> = read(&self.smos, self.n * std::mem::size_of::<SmoGpu<R>>())?
            .map(|b| bytemuck::pod_collect_to_vec(&b));
        let mekfs: Option<Vec<MekfGpu<R>>> = read(&self.mekfs, self.n * std::mem::size_of::<MekfGpu<R>>())?
            .map(|b| bytemuck::pod_collect_to_vec(&b));
        Ok((0..self.n)
            .map(|i| {
                let mut b = Bank::new(&params[i]);
                if let Some(f) = &filters {
                    b.kf = f[2 * i].to_reference();
                    b.ekf = f[2 * i + 1].to_reference();
                }
                if let Some(m) = &mekfs {
                    b.mekf = m[i].to_reference();
                }
                if let Some(s) = &smos {
                    b.smo = s[i].to_reference();
                }
                b
            })
            .collect())
    }
}

impl<R: Real> Filter7Gpu<R> {
    /// The reference filter.
    pub fn to_reference(&self) -> attmc_reference::ekf::Filter7 {
        attmc_reference::ekf::Filter7 {
            x: attmc_reference::nalgebra::SVector::from_fn(|i, _| self.x[i].to_f64()),
            p: attmc_reference::nalgebra::SMatrix::from_fn(|i, j| self.p[i * 7 + j].to_f64()),
        }
    }
}

impl<R: Real> SmoGpu<R> {
    /// The reference observer.
    pub fn to_reference(&self) -> attmc_reference::smo::Smo {
        attmc_reference::smo::Smo {
            w: attmc_reference::nalgebra::Vector3::from_fn(|i, _| self.w[i].to_f64()),
            q: attmc_reference::quaternion::Quat(self.q.map(|v| v.to_f64())),
        }
    }
}

impl<R: Real> MekfGpu<R> {
    /// The reference MEKF.
    pub fn to_reference(&self) -> Mekf {
        use attmc_reference::nalgebra::Vector3;
        let v3 = |a: &[R], k: usize| Vector3::new(a[k].to_f64(), a[k + 1].to_f64(), a[k + 2].to_f64());
        Mekf {
            initialised: self.initialised.to_f64() != 0.0,
            q: attmc_reference::quaternion::Quat(self.q.map(|v| v.to_f64())),
            q_lo: attmc_reference::quaternion::Quat(self.q_lo.map(|v| v.to_f64())),
            bias: v3(&self.bias, 0),
            scale: v3(&self.scale, 0),
            mis: std::array::from_fn(|h| v3(&self.mis, 3 * h)),
            lf: std::array::from_fn(|h| (v3(&self.lf_a, 3 * h), v3(&self.lf_b, 3 * h))),
            bias_lo: v3(&self.bias_lo, 0),
            scale_lo: v3(&self.scale_lo, 0),
            mis_lo: std::array::from_fn(|h| v3(&self.mis_lo, 3 * h)),
            lf_lo: std::array::from_fn(|h| (v3(&self.lf_a_lo, 3 * h), v3(&self.lf_b_lo, 3 * h))),
            p: attmc_reference::nalgebra::SMatrix::from_fn(|i, j| self.p[mekf_p_index(i, j)].to_f64()),
            p_lo: attmc_reference::nalgebra::SMatrix::from_fn(|i, j| self.p_lo[mekf_p_index(i, j)].to_f64()),
            w: v3(&self.w, 0),
        }
    }
}

/// Run truth and the estimators of `variant` as `d` says on the GPU at precision `R`.
#[allow(clippy::too_many_arguments)]
pub fn run_pipeline<R: Real>(
    gpu: &GpuContext,
    params: &[InstanceParams],
    seed: u64,
    run_base: u32,
    d: Dispatch,
    trace: bool,
    variant: Variant,
) -> Result<PipelineRun, GpuError> {
    let pipeline = gpu.pipeline_variant(&PIPELINE, R::PRECISION, d.workgroup_size, &variant.defines())?;
    let chunk = gpu.pipeline_chunk(d.chunk).min(d.steps.max(1));
    let n = params.len();
    let batch = PipelineBatch::<R>::for_variant(gpu, params, if trace { chunk } else { 1 }, variant);
    let w = PIPELINE_TRACE_WIDTH;
    let mut out = if trace { vec![0.0; n * d.steps as usize * w] } else { Vec::new() };
    let mut step0 = 0;
    while step0 < d.steps {
        let k = chunk.min(d.steps - step0);
        let vals =
            batch.dispatch(gpu, &pipeline, seed, run_base, step0, k, d.workgroup_size, trace, NO_WINDOW)?;
        if trace {
            for i in 0..n {
                for j in 0..k as usize {
                    let src = (i * k as usize + j) * w;
                    let dst = (i * d.steps as usize + step0 as usize + j) * w;
                    out[dst..dst + w].copy_from_slice(&vals[src..src + w]);
                }
            }
        }
        step0 += k;
    }
    gpu.wait()?;
    Ok(PipelineRun { trace: out })
}

#[cfg(test)]
mod tests {
    use super::*;
    use attmc_shaders::Precision;

    macro_rules! all {
        ($r:ty, $p:expr) => {
            check_layout!(
                PIPELINE,
                EstimatorParamsGpu<$r>,
                "EstimatorParamsGpu",
                $p,
                [
                    initial_q_bl,
                    initial_rate,
                    kf,
                    ekf,
                    smo_luenberger,
                    smo_switching,
                    smo_boundary_layer,
                    smo_substeps,
                    mekf_p0_attitude,
                    mekf_p0_bias,
                    mekf_p0_scale,
                    mekf_p0_mis,
                    mekf_q_mis,
                    mekf_lf_variance,
                ]
            );
            check_layout!(PIPELINE, Filter7Gpu<$r>, "Filter7Gpu", $p, [x, p]);
            check_layout!(PIPELINE, SmoGpu<$r>, "SmoGpu", $p, [w, q]);
            check_layout!(
                PIPELINE,
                MekfGpu<$r>,
                "MekfGpu",
                $p,
                [
                    initialised,
                    q,
                    q_lo,
                    bias,
                    scale,
                    mis,
                    lf_a,
                    lf_b,
                    bias_lo,
                    scale_lo,
                    mis_lo,
                    lf_a_lo,
                    lf_b_lo,
                    w,
                    p,
                    p_lo
                ]
            );
        };
    }

    /// P's pair goes to the packed upper triangle and comes back as the reference's full
    /// symmetric matrix, every entry bit for bit (f64).
    #[test]
    fn the_mekf_covariance_round_trips_through_its_packed_triangle() {
        let mut m = Mekf::default();
        for i in 0..N {
            for j in i..N {
                let v = (1 + i * N + j) as f64 * 1.25e-3;
                (m.p[(i, j)], m.p[(j, i)]) = (v, v);
                (m.p_lo[(i, j)], m.p_lo[(j, i)]) = (v * 1e-17, v * 1e-17);
            }
        }
        let back = mekf::<f64>(&m).to_reference();
        assert_eq!(back.p, m.p);
        assert_eq!(back.p_lo, m.p_lo);
    }

    #[test]
    fn host_structs_match_their_wgsl_twins() {
        all!(f32, Precision::F32);
        all!(f64, Precision::F64);
    }
}
