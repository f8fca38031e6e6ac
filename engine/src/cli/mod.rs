//! The `attmc` command line: a thin front end over the library.
//!
//! Exit codes: 0 success; 2 bad input (arguments, scenario, output directory); 1 anything else.

use crate::campaign::{Backend as CampaignBackend, Campaign};
use crate::gpu;
use crate::output::{self, AtomicFile};
use crate::scenario::{PRESETS, Scenario};
use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

const VALIDATE_EXIT_CODES: &str = "Exit codes:\n  0  GPU and reference agree within tolerance\n  1  they do not, or another failure\n  2  bad input: arguments, scenario file";
const EXIT_CODES: &str = "Exit codes:\n  0  success\n  2  bad input: arguments, scenario file, output directory\n  1  any other failure";

/// Monte Carlo campaigns of spacecraft attitude estimation.
#[derive(Parser, Debug)]
#[command(name = "attmc", version, about, after_help = EXIT_CODES)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario and write its outputs.
    #[command(after_help = EXIT_CODES)]
    Run(RunArgs),
    /// List or print the embedded scenario presets.
    #[command(subcommand, after_help = EXIT_CODES)]
    Scenario(ScenarioCmd),
    /// Run a scenario on the GPU and on the reference with the same seed and compare every
    /// ensemble statistic; exit 0 when all agree within tolerance, 1 when not.
    #[command(after_help = VALIDATE_EXIT_CODES)]
    Validate(ValidateArgs),
    /// Sweep scenario parameters (a grid or a Latin hypercube): every point × its runs in one
    /// campaign; per-point figures, the best point by each criterion and the Pareto front.
    #[command(after_help = EXIT_CODES)]
    Sweep(SweepArgs),
    /// Re-run one run of a finished campaign on the reference with a full per-step trace (the
    /// same random streams) and set it beside that run's recorded summary.
    #[command(after_help = EXIT_CODES)]
    Replay(ReplayArgs),
    /// Merge the output directories of a campaign's shards (`run --shard i/n`) exactly.
    #[command(after_help = EXIT_CODES)]
    Merge(MergeArgs),
    /// List the GPU adapters with their features and limits.
    #[command(after_help = EXIT_CODES)]
    Devices {
        /// Print only the adapter `attmc run` would use (set ATTMC_ADAPTER to choose another).
        #[arg(long)]
        selected: bool,
    },
}

#[derive(Subcommand, Debug)]
enum ScenarioCmd {
    /// List the presets.
    List,
    /// Print a preset (or a scenario file, normalised) as TOML that loads back unchanged.
    Show {
        /// Preset name or TOML file.
        name: String,
    },
    /// Check a scenario file and report every problem.
    Check {
        /// Preset name or TOML file.
        name: String,
    },
}

/// Where a campaign runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Backend {
    /// A hardware GPU when there is one; otherwise the reference on the CPU: on a machine with
    /// only software Vulkan (llvmpipe) a large f32 campaign runs 1.5–2× the CPU (256 runs ×
    /// 30 s: CPU 1.2–1.3e5, llvmpipe f32 1.9–2.5e5, f64 1.2–1.6e5 instance-steps/s), but a
    /// small one is much slower (the default one-run scenario: CPU 0.7 s, llvmpipe 21 s) and
    /// its shaders take minutes to compile the first time (benchmarks/README.md).
    Auto,
    /// The f64 reference models on all CPU cores.
    Cpu,
    /// The WGSL pipeline on the best adapter: a real GPU first, then software Vulkan
    /// (ATTMC_ADAPTER picks another).
    Gpu,
}

/// GPU arithmetic precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum PrecisionArg {
    /// 32-bit floats.
    F32,
    /// 64-bit floats (adapters with SHADER_F64).
    F64,
}

impl PrecisionArg {
    fn precision(self) -> attmc_shaders::Precision {
        match self {
            PrecisionArg::F32 => attmc_shaders::Precision::F32,
            PrecisionArg::F64 => attmc_shaders::Precision::F64,
        }
    }
}

#[derive(clap::Args, Debug)]
struct ValidateArgs {
    /// Preset name or TOML scenario file.
    #[arg(long, default_value = "thesis-case1")]
    scenario: String,
    /// Number of Monte Carlo runs.
    #[arg(long, default_value_t = 16)]
    runs: u32,
    /// Override the scenario's duration, s.
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
    duration: f64,
    /// Campaign seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// GPU precision (tolerances differ: see `attmc::validate`).
    #[arg(long, value_enum, default_value_t = PrecisionArg::F64)]
    precision: PrecisionArg,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Preset name or TOML scenario file [default: thesis-case1].
    #[arg(long)]
    scenario: Option<String>,
    /// Number of Monte Carlo runs of the whole campaign (all shards) [default: 1].
    #[arg(long)]
    runs: Option<u32>,
    /// Override the scenario's duration, s.
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Campaign seed (64 bits): run i of seed s is the same wherever and however it runs [default: 1].
    #[arg(long)]
    seed: Option<u64>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "attmc-out")]
    out: PathBuf,
    /// Where to run [default: auto].
    #[arg(long, value_enum)]
    backend: Option<Backend>,
    /// GPU arithmetic precision [default: f32].
    #[arg(long, value_enum)]
    precision: Option<PrecisionArg>,
    /// Runs whose full per-step traces (truth, sensor outputs, control, every estimator's
    /// estimate) are written to timeseries.csv, computed on the backend the campaign runs on
    /// (comma-separated indices; empty for none).
    #[arg(long, default_value = "0")]
    trace_runs: String,
    /// Run only shard i of n (0-based): runs [i N / n, (i + 1) N / n); `attmc merge` combines
    /// the shards' directories.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Runs per checkpointed block (a kill loses at most one block) [default: 1024 on the CPU,
    /// 65536 on a GPU].
    #[arg(long)]
    block_runs: Option<u32>,
    /// Finish the unfinished campaign in DIR (its checkpoint gives every setting; options
    /// given as well must agree with it).
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    resume: Option<PathBuf>,
    /// No progress or summary on stderr.
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args, Debug)]
struct SweepArgs {
    /// Preset name or TOML scenario file.
    #[arg(long, default_value = "thesis-case1")]
    scenario: String,
    /// A swept parameter: PATH=LO:HI:N (N values from LO to HI), PATH=V1,V2,.. or, with
    /// --lhs, PATH=LO:HI. PATH is a scenario field (a unique suffix is enough:
    /// smo.switching_gain); an array field without [i] gets the value in every element.
    #[arg(long = "param", value_name = "PATH=SPEC", required = true)]
    params: Vec<String>,
    /// Latin hypercube of this many points over the --param ranges instead of their grid.
    #[arg(long, value_name = "POINTS")]
    lhs: Option<u32>,
    /// Monte Carlo runs per point (point p's run m uses run m's random streams: common random
    /// numbers across points).
    #[arg(long, default_value_t = 16)]
    runs: u32,
    /// Override the scenario's duration, s.
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Campaign seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The estimator whose figures rank the points.
    #[arg(long, value_enum, default_value_t = EstimatorArg::Smo)]
    estimator: EstimatorArg,
    /// Output directory (created if missing).
    #[arg(long, default_value = "attmc-sweep")]
    out: PathBuf,
    /// Where to run.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    backend: Backend,
    /// GPU arithmetic precision.
    #[arg(long, value_enum, default_value_t = PrecisionArg::F32)]
    precision: PrecisionArg,
    /// No progress or summary on stderr.
    #[arg(long)]
    quiet: bool,
}

/// An estimator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum EstimatorArg {
    /// Linear Kalman filter.
    Kf,
    /// Extended Kalman filter.
    Ekf,
    /// Multiplicative EKF with misalignment states.
    Mekf,
    /// Sliding-mode observer.
    Smo,
}

impl EstimatorArg {
    fn index(self) -> usize {
        use attmc_reference::bank;
        match self {
            EstimatorArg::Kf => bank::KF,
            EstimatorArg::Ekf => bank::EKF,
            EstimatorArg::Mekf => bank::MEKF,
            EstimatorArg::Smo => bank::SMO,
        }
    }
}

#[derive(clap::Args, Debug)]
struct ReplayArgs {
    /// Which run of the campaign.
    #[arg(long)]
    run: u32,
    /// A finished campaign's output directory.
    dir: PathBuf,
    /// Where to write the per-step trace [default: DIR/replay/run-I.csv].
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
struct MergeArgs {
    /// The shards' output directories (every shard of one campaign, any order).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output directory of the merged campaign.
    #[arg(long, default_value = "attmc-merged")]
    out: PathBuf,
    /// No summary on stderr.
    #[arg(long)]
    quiet: bool,
}

/// A CLI failure and its exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: exit code 2.
    #[error("{0}")]
    Input(String),
    /// Anything else: exit code 1.
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

impl CliError {
    /// The documented exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) => 2,
            CliError::Other(_) => 1,
        }
    }
}

impl From<crate::scenario::ScenarioError> for CliError {
    fn from(e: crate::scenario::ScenarioError) -> Self {
        CliError::Input(e.to_string())
    }
}

impl From<crate::campaign::CampaignError> for CliError {
    fn from(e: crate::campaign::CampaignError) -> Self {
        match e {
            crate::campaign::CampaignError::Scenario(s) => CliError::Input(s.to_string()),
            other => CliError::Other(other.into()),
        }
    }
}

/// Parse `args` (including the program name) and run; clap's own usage errors exit with 2.
pub fn main_with_args<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    // Logging through RUST_LOG (default: warnings); a second call (tests) keeps the first logger.
    let _ = env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn"))
        .format_target(false)
        .try_init();
    match try_main(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

fn try_main(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Run(a) => run(a),
        Command::Validate(a) => validate(a),
        Command::Sweep(a) => sweep(a),
        Command::Replay(a) => replay(a),
        Command::Merge(a) => merge(a),
        Command::Scenario(ScenarioCmd::List) => {
            for p in PRESETS {
                println!("{:<14} {}", p.name, p.summary);
            }
            Ok(())
        }
        Command::Scenario(ScenarioCmd::Show { name }) => {
            match crate::scenario::preset(&name) {
                Some(p) => print!("{}", p.toml),
                None => print!("{}", Scenario::load(&name)?.to_toml()),
            }
            Ok(())
        }
        Command::Scenario(ScenarioCmd::Check { name }) => {
            let s = Scenario::load(&name)?;
            let t = s.timing();
            println!(
                "{name}: valid; {} steps of {} s, {} dispersed parameters",
                t.steps,
                s.dt_s,
                s.dispersed_paths().len()
            );
            Ok(())
        }
        Command::Devices { selected: true } => {
            let g = gpu::GpuContext::new().map_err(|e| CliError::Other(e.into()))?;
            println!("selected {}", g.report);
            Ok(())
        }
        Command::Devices { selected: false } => {
            let list = gpu::list_adapters();
            if list.is_empty() {
                return Err(CliError::Other(anyhow::anyhow!("{}", gpu::INSTALL_HINT)));
            }
            for (i, a) in list.iter().enumerate() {
                println!("[{i}] {a}");
            }
            Ok(())
        }
    }
}

/// Make sure `dir` exists and is writable, before any work is done.
pub fn prepare_out_dir(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Input(format!("--out {}: cannot create directory: {e}", dir.display())))?;
    let probe = dir.join(format!(".attmc-write-test.{}", std::process::id()));
    std::fs::write(&probe, b"")
        .map_err(|e| CliError::Input(format!("--out {}: directory is not writable: {e}", dir.display())))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

fn parse_trace_runs(text: &str, runs: u32) -> Result<Vec<u32>, CliError> {
    let mut v = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let r: u32 = part
            .parse()
            .map_err(|_| CliError::Input(format!("--trace-runs: `{part}` is not a run index")))?;
        if r >= runs {
            return Err(CliError::Input(format!("--trace-runs: run {r} is not in 0..{runs}")));
        }
        if !v.contains(&r) {
            v.push(r);
        }
    }
    v.sort_unstable();
    Ok(v)
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> CliError + '_ {
    move |e| CliError::Other(anyhow::anyhow!("{}: {e}", path.display()))
}

fn load_scenario(name: &str, duration: Option<f64>) -> Result<Scenario, CliError> {
    let mut scenario = Scenario::load(name)?;
    if let Some(d) = duration {
        scenario.duration_s = d;
        scenario.validate(&format!("{name} with --duration {d}")).map_err(|e| {
            CliError::Input(e.to_string().replace("`duration_s`", "`duration_s` (--duration)"))
        })?;
    }
    Ok(scenario)
}

/// The GPU for `backend`, or a clear error saying how to get one; `None` for the CPU.
fn open_gpu(backend: Backend) -> Result<Option<gpu::GpuContext>, CliError> {
    match backend {
        Backend::Cpu => return Ok(None),
        Backend::Auto => {
            return Ok(match gpu::GpuContext::new() {
                Ok(g) if g.report.device_type != wgpu::DeviceType::Cpu => Some(g),
                Ok(g) => {
                    eprintln!(
                        "attmc: only a software adapter ({}) is present; running on the CPU reference, \
                         which is faster here (--backend gpu forces the adapter)",
                        g.report.name
                    );
                    None
                }
                Err(_) => None,
            });
        }
        Backend::Gpu => {}
    }
    gpu::GpuContext::new()
        .map(Some)
        .map_err(|e| CliError::Other(anyhow::anyhow!("{e}; or run on the CPU reference with --backend cpu")))
}

fn validate(a: ValidateArgs) -> Result<(), CliError> {
    if a.runs == 0 {
        return Err(CliError::Input("--runs must be at least 1".into()));
    }
    let scenario = load_scenario(&a.scenario, Some(a.duration))?;
    for r in 0..a.runs {
        scenario.instance(a.seed, r)?;
    }
    let gpu = open_gpu(Backend::Gpu)?.expect("GPU backend");
    let precision = a.precision.precision();
    eprintln!(
        "attmc validate: {} — {} run(s) of {} s, seed {}: GPU adapter {} ({precision}) vs the f64 reference",
        scenario.name, a.runs, scenario.duration_s, a.seed, gpu.report.name
    );
    let mut c = Campaign::new(scenario, a.runs);
    c.seed = a.seed;
    c.precision = precision;
    let g = c.run(Some(&gpu), |_| {})?;
    c.backend = CampaignBackend::Cpu;
    let r = c.run(None, |_| {})?;
    let rows = crate::validate::compare(&g.stats, &r.stats, precision);
    println!(
        "{:<5} {:<16} {:>12} {:>12} {:>10} {:>7}  result",
        "est", "metric", "mean rel", "std rel", "tolerance", "counts"
    );
    let mut ok = g.stats.excluded == r.stats.excluded;
    for row in &rows {
        println!(
            "{:<5} {:<16} {:>12.3e} {:>12.3e} {:>10.1e} {:>7}  {}",
            row.estimator,
            row.metric,
            row.mean_rel,
            row.std_rel,
            row.tolerance,
            if row.counts_equal { "equal" } else { "DIFFER" },
            if row.ok() { "ok" } else { "FAIL" }
        );
        ok &= row.ok();
    }
    println!(
        "diverged runs per estimator (kf, ekf, mekf, smo): GPU {:?}, reference {:?}",
        g.stats.excluded, r.stats.excluded
    );
    if ok {
        println!("attmc validate: PASS");
        Ok(())
    } else {
        Err(CliError::Other(anyhow::anyhow!(
            "attmc validate: FAIL (GPU and reference disagree beyond tolerance)"
        )))
    }
}

/// A progress bar on stderr (runs done, instance-steps/s, ETA), shown once the work has taken
/// more than a second, never with `--quiet` or when stderr is not a terminal.
pub(crate) struct Progress {
    bar: indicatif::ProgressBar,
    t0: std::time::Instant,
    shown: bool,
    quiet: bool,
    steps_per_run: f64,
    base: u64,
}

impl Progress {
    pub(crate) fn new(total_runs: u64, already_done: u64, steps_per_run: u32, quiet: bool) -> Self {
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(total_runs),
            indicatif::ProgressDrawTarget::hidden(),
        );
        bar.set_style(
            indicatif::ProgressStyle::with_template("  {bar:30} {pos}/{len} runs  {msg}  ETA {eta}")
                .expect("a valid template"),
        );
        bar.set_position(already_done);
        let t0 = std::time::Instant::now();
        Self { bar, t0, shown: false, quiet, steps_per_run: f64::from(steps_per_run), base: already_done }
    }

    pub(crate) fn set(&mut self, done: u64) {
        let secs = self.t0.elapsed().as_secs_f64();
        if !self.shown && !self.quiet && secs > 1.0 {
            self.bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            self.shown = true;
        }
        let rate = (done.saturating_sub(self.base)) as f64 * self.steps_per_run / secs.max(1e-9);
        self.bar.set_message(format!("{rate:.3e} instance-steps/s"));
        self.bar.set_position(done);
    }

    pub(crate) fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

fn input_err(e: crate::job::JobError) -> CliError {
    match e {
        crate::job::JobError::Input(m) => CliError::Input(m),
        crate::job::JobError::Campaign(c) => c.into(),
        crate::job::JobError::Io(m) => CliError::Other(anyhow::anyhow!(m)),
    }
}

fn print_headline(records: &[crate::campaign::RunRecord]) {
    eprintln!(
        "  {:<5} {:>8} {:>14} {:>14} {:>12} {:>12} {:>14} {:>14}",
        "",
        "diverged",
        "att rms mean\"",
        "att rms p95\"",
        "conv med s",
        "chatter\"",
        "thesis mis\"",
        "mekf mis\""
    );
    for h in crate::campaign::headline(records) {
        eprintln!(
            "  {:<5} {:>8} {:>14.3} {:>14.3} {:>12.1} {:>12.3} {:>14.3} {:>14.3}",
            h.estimator,
            h.diverged,
            h.att_rms_mean_arcsec,
            h.att_rms_p95_arcsec,
            h.convergence_median_s,
            h.chatter_mean_arcsec,
            h.thesis_mis_rms_arcsec,
            h.mekf_mis_rms_arcsec
        );
    }
}

/// Check that an option given together with --resume agrees with the checkpoint.
fn agree<T: PartialEq + std::fmt::Debug>(
    opt: &str,
    given: Option<T>,
    stored: T,
    dir: &Path,
) -> Result<(), CliError> {
    match given {
        Some(g) if g != stored => Err(CliError::Input(format!(
            "--resume {}: {opt} {g:?} disagrees with the checkpoint's {stored:?} (leave it out to resume)",
            dir.display()
        ))),
        _ => Ok(()),
    }
}

fn run(a: RunArgs) -> Result<(), CliError> {
    let dir = a.resume.clone().unwrap_or_else(|| a.out.clone());
    let (job, resume_from, gpu) = if let Some(rdir) = &a.resume {
        let (job, st) = crate::job::Job::resume(rdir, Default::default()).map_err(input_err)?;
        let id = &st.identity;
        if let Some(name) = &a.scenario {
            let given = load_scenario(name, a.duration)?;
            if given.to_toml() != id.scenario_toml {
                return Err(CliError::Input(format!(
                    "--resume {}: the checkpoint is a campaign of scenario `{}`; --scenario {name}{} is another scenario",
                    rdir.display(),
                    job.campaign.scenario.name,
                    a.duration.map(|d| format!(" --duration {d}")).unwrap_or_default()
                )));
            }
        } else if a.duration.is_some() {
            agree("--duration", a.duration, job.campaign.scenario.duration_s, rdir)?;
        }
        agree("--runs", a.runs, id.runs, rdir)?;
        agree("--seed", a.seed, id.seed, rdir)?;
        agree("--block-runs", a.block_runs, id.block_runs, rdir)?;
        let shard = a.shard.as_deref().map(crate::job::Shard::parse).transpose().map_err(CliError::Input)?;
        agree("--shard", shard, st.shard, rdir)?;
        let stored_backend = match id.backend() {
            CampaignBackend::Gpu => Backend::Gpu,
            CampaignBackend::Cpu => Backend::Cpu,
        };
        agree("--backend", a.backend.filter(|b| *b != Backend::Auto), stored_backend, rdir)?;
        if stored_backend == Backend::Gpu {
            agree("--precision", a.precision.map(|p| p.precision().to_string()), id.precision.clone(), rdir)?;
        }
        let gpu = open_gpu(stored_backend)?;
        (job, Some(st), gpu)
    } else {
        let runs = a.runs.unwrap_or(1);
        if runs == 0 {
            return Err(CliError::Input("--runs must be at least 1".into()));
        }
        let shard = match &a.shard {
            Some(t) => crate::job::Shard::parse(t).map_err(CliError::Input)?,
            None => crate::job::Shard::WHOLE,
        };
        if a.block_runs == Some(0) {
            return Err(CliError::Input("--block-runs must be at least 1".into()));
        }
        let scenario = load_scenario(a.scenario.as_deref().unwrap_or("thesis-case1"), a.duration)?;
        let seed = a.seed.unwrap_or(1);
        parse_trace_runs(&a.trace_runs, runs)?;
        // Every run's parameters must be drawable before any work starts.
        for r in 0..runs {
            scenario.instance(seed, r)?;
        }
        if crate::job::checkpoint(&dir).is_some() {
            return Err(CliError::Input(format!(
                "--out {}: holds an unfinished campaign; finish it with `attmc run --resume {}` or remove the directory",
                dir.display(),
                dir.display()
            )));
        }
        prepare_out_dir(&dir)?;
        let gpu = open_gpu(a.backend.unwrap_or(Backend::Auto))?;
        let mut campaign = Campaign::new(scenario, runs);
        campaign.seed = seed;
        campaign.precision = a.precision.unwrap_or(PrecisionArg::F32).precision();
        campaign.backend = if gpu.is_some() { CampaignBackend::Gpu } else { CampaignBackend::Cpu };
        let block = a.block_runs.unwrap_or(if gpu.is_some() { 1 << 16 } else { 1024 });
        (crate::job::Job::new(campaign, runs, shard, block, dir.clone()), None, gpu)
    };
    let scenario = job.campaign.scenario.clone();
    let shard_runs = job.campaign.runs.clone();
    let traced: Vec<u32> = parse_trace_runs(&a.trace_runs, job.identity.runs)?
        .into_iter()
        .filter(|r| shard_runs.contains(r))
        .collect();
    let device = match &gpu {
        Some(g) => g.report.name.clone(),
        None => format!("reference ({} threads)", rayon::current_num_threads()),
    };
    if !a.quiet {
        let how = match &gpu {
            Some(g) => format!("GPU adapter {} ({})", g.report.name, job.identity.precision),
            None => format!("backend cpu, f64 reference ({} threads)", rayon::current_num_threads()),
        };
        let part = if job.shard == crate::job::Shard::WHOLE {
            String::new()
        } else {
            format!(
                ", shard {}/{} = runs {}..{}",
                job.shard.index, job.shard.count, shard_runs.start, shard_runs.end
            )
        };
        let resumed = resume_from.as_ref().map_or(String::new(), |st| {
            format!(", resuming after {} block(s) of {}", st.blocks_done, st.identity.block_runs)
        });
        eprintln!(
            "attmc: {} — {} run(s) of {} s, seed {}{part}{resumed}, {how}",
            scenario.name, job.identity.runs, scenario.duration_s, job.identity.seed
        );
    }
    let already =
        resume_from.as_ref().map_or(0, |st| u64::from(st.blocks_done) * u64::from(st.identity.block_runs));
    let mut progress = Progress::new(
        shard_runs.len() as u64,
        already.min(shard_runs.len() as u64),
        scenario.timing().steps,
        a.quiet,
    );
    let fin = job
        .run(gpu.as_ref(), &device, resume_from, |done| progress.set(u64::from(done)))
        .map_err(input_err)?;
    progress.finish();
    let manifest = crate::report::write_campaign_dir(&crate::report::CampaignDir {
        kind: "run",
        dir: &dir,
        scenario: &scenario,
        state: &fin.state,
        stats: &fin.stats,
        records: &fin.records,
        runs_file: Some(&fin.runs_file),
        traced: &traced,
        trace: &|r| Ok(job.campaign.trace(gpu.as_ref(), r)?),
    })?;
    if !a.quiet {
        eprintln!(
            "  {:.2} s of computation, {:.3e} instance-steps/s (truth, sensors and four estimators)",
            manifest.compute_s, manifest.instance_steps_per_s
        );
        print_headline(&fin.records);
        eprintln!("attmc: wrote {} in {}", manifest.files.join(", "), dir.display());
    }
    Ok(())
}

fn merge(a: MergeArgs) -> Result<(), CliError> {
    let (state, stats, records) = crate::job::merge(&a.dirs).map_err(input_err)?;
    let scenario = state.identity.scenario()?;
    prepare_out_dir(&a.out)?;
    let manifest = crate::report::write_campaign_dir(&crate::report::CampaignDir {
        kind: "merge",
        dir: &a.out,
        scenario: &scenario,
        state: &state,
        stats: &stats,
        records: &records,
        runs_file: None,
        traced: &[],
        trace: &|_| Err(anyhow::anyhow!("a merge writes no traces")),
    })?;
    if !a.quiet {
        eprintln!("attmc merge: {} shard(s), {} runs of {}", a.dirs.len(), records.len(), scenario.name);
        print_headline(&records);
        eprintln!("attmc: wrote {} in {}", manifest.files.join(", "), a.out.display());
    }
    Ok(())
}

fn replay(a: ReplayArgs) -> Result<(), CliError> {
    let path = a.dir.join(crate::job::CAMPAIGN_FILE);
    if !path.exists() {
        return Err(CliError::Input(format!(
            "replay: {} is not a finished attmc campaign directory (no {})",
            a.dir.display(),
            crate::job::CAMPAIGN_FILE
        )));
    }
    let st = crate::job::read_state(&path).map_err(input_err)?;
    let scenario = st.identity.scenario()?;
    let range = st.identity.shard_range(st.shard);
    if !range.contains(&a.run) {
        return Err(CliError::Input(format!(
            "replay: --run {} is not in this directory's runs {}..{}",
            a.run, range.start, range.end
        )));
    }
    let records =
        output::read_runs(&a.dir.join("runs.csv"), &scenario.dispersed_paths()).map_err(CliError::Input)?;
    let recorded = records
        .iter()
        .find(|r| r.run == a.run)
        .ok_or_else(|| CliError::Input(format!("replay: run {} is not in runs.csv", a.run)))?;
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("replay").join(format!("run-{}.csv", a.run)));
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        prepare_out_dir(parent)?;
    }
    let (p, _) = scenario.instance(st.identity.seed, a.run)?;
    let set = crate::campaign::settings(&scenario);
    let mut f = AtomicFile::create(&out).map_err(io_err(&out))?;
    let n_heads = scenario.star_tracker.heads.len();
    let f64_trace = attmc_shaders::Precision::F64;
    let mut att_errs: Vec<[Option<f64>; 4]> = Vec::with_capacity(set.steps as usize);
    let replayed = {
        let mut w = csv::Writer::from_writer(f.writer());
        w.write_record(crate::trace::header(n_heads)).map_err(anyhow::Error::from)?;
        let mut err = None;
        let o = attmc_reference::run::simulate_traced(&p, st.identity.seed, a.run, &set, |v| {
            let step = crate::trace::TraceStep::from_view(&p, v);
            att_errs.push(std::array::from_fn(|e| step.att_err_arcsec(e)));
            if err.is_none() {
                err = w.write_record(crate::trace::row(a.run, &step, n_heads, f64_trace)).err();
            }
        });
        if let Some(e) = err {
            return Err(CliError::Other(e.into()));
        }
        w.flush().map_err(anyhow::Error::from)?;
        o
    };
    f.commit().map_err(io_err(&out))?;
    println!(
        "attmc replay: run {} of {} (seed {}), recorded on {} ({}), replayed on the f64 reference",
        a.run, scenario.name, st.identity.seed, st.device, st.identity.precision
    );
    println!("{:<5} {:<22} {:>16} {:>16} {:>12}", "est", "summary", "recorded", "replayed", "rel diff");
    for (e, name) in attmc_reference::bank::NAMES.iter().enumerate() {
        let (g, r) = (&recorded.summary[e], &replayed.summary[e]);
        for (what, x, y) in [
            ("att_rms_arcsec", g.att_rms_arcsec, r.att_rms_arcsec),
            ("att_max_arcsec", g.att_max_arcsec, r.att_max_arcsec),
            ("convergence_s", g.convergence_s, r.convergence_s),
            ("chatter_arcsec", g.chatter_arcsec, r.chatter_arcsec),
            ("diverged", f64::from(u8::from(g.diverged)), f64::from(u8::from(r.diverged))),
        ] {
            let rel = if x == y { 0.0 } else { (x - y).abs() / x.abs().max(y.abs()) };
            println!("{name:<5} {what:<22} {x:>16.6e} {y:>16.6e} {rel:>12.2e}");
        }
    }
    println!("trace: {} ({} steps)", out.display(), set.steps);
    // The campaign's own trace of this run, when it made one: how far its attitude errors are
    // from the replay's, step by step.
    let recorded = a.dir.join("timeseries.csv");
    if recorded.exists() {
        match crate::trace::att_err_gap(&recorded, a.run, &att_errs) {
            Ok(Some(gap)) => {
                let per: Vec<String> = attmc_reference::bank::NAMES
                    .iter()
                    .zip(gap)
                    .map(|(n, g)| format!("{n} {g:.2e}"))
                    .collect();
                println!(
                    "recorded trace (timeseries.csv, {} on {}) vs replayed: largest |Δ att err| per step, arcsec: {}",
                    st.identity.precision,
                    st.device,
                    per.join(", ")
                );
            }
            Ok(None) => {}
            Err(e) => eprintln!("attmc replay: cannot compare with the recorded trace: {e}"),
        }
    }
    Ok(())
}

fn sweep(a: SweepArgs) -> Result<(), CliError> {
    use crate::sweep::{self as sw, CRITERIA};
    if a.runs == 0 {
        return Err(CliError::Input("--runs must be at least 1".into()));
    }
    let scenario = load_scenario(&a.scenario, a.duration)?;
    let params: Vec<sw::SweptParam> = a
        .params
        .iter()
        .map(|t| sw::parse_param(&scenario, t))
        .collect::<Result<_, _>>()
        .map_err(CliError::Input)?;
    for (i, p) in params.iter().enumerate() {
        if params[..i].iter().any(|q| q.path == p.path) {
            return Err(CliError::Input(format!("--param `{}`: swept twice", p.name)));
        }
    }
    let pts = sw::points(&params, a.lhs, a.seed).map_err(CliError::Input)?;
    // Every point's scenario and every run's draws must be valid before any work starts.
    let plan = sw::Plan::new(scenario, params, pts, a.runs, a.seed)?;
    prepare_out_dir(&a.out)?;
    let gpu = open_gpu(a.backend)?;
    let precision = a.precision.precision();
    if !a.quiet {
        let how = match &gpu {
            Some(g) => format!("GPU adapter {} ({precision})", g.report.name),
            None => format!("backend cpu, f64 reference ({} threads)", rayon::current_num_threads()),
        };
        eprintln!(
            "attmc sweep: {} — {} point(s) × {} run(s) of {} s, seed {}, {how}",
            plan.base.name,
            plan.points.len(),
            a.runs,
            plan.base.duration_s,
            a.seed
        );
    }
    let total = plan.points.len() as u64 * u64::from(a.runs);
    let mut progress = Progress::new(total, 0, plan.base.timing().steps, a.quiet);
    let out = plan.run(gpu.as_ref().map(|g| (g, precision)), |d| progress.set(u64::from(d)))?;
    progress.finish();
    let e = a.estimator.index();
    let rank = out.write(&a.out, e).map_err(CliError::Other)?;
    if !a.quiet {
        eprintln!("  best {} point by criterion:", attmc_reference::bank::NAMES[e]);
        for (c, crit) in CRITERIA.iter().enumerate() {
            let b = rank.best[c];
            eprintln!(
                "    {crit:<22} point {b:>3}: {} ({:.4})",
                out.describe(b),
                out.results[b].criteria(e)[c]
            );
        }
        eprintln!("  Pareto front: points {:?}", rank.pareto);
        eprintln!("attmc: wrote {} in {}", rank.manifest.files.join(", "), a.out.display());
    }
    Ok(())
}
