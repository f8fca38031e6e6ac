//! The `attmc` command line: a thin front end over the library.
//!
//! Exit codes: 0 success; 2 bad input (arguments, scenario, output directory); 1 anything else.

use crate::campaign::{Backend as CampaignBackend, Campaign};
use crate::cpu;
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
    /// A hardware GPU when there is one; otherwise the reference on the CPU, which on a machine
    /// with only software Vulkan (llvmpipe) is faster than the WGSL pipeline there (measured 7×
    /// at 512 runs, ~200× for one run; benchmarks/README.md).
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
    /// Preset name or TOML scenario file.
    #[arg(long, default_value = "thesis-case1")]
    scenario: String,
    /// Number of Monte Carlo runs.
    #[arg(long, default_value_t = 1)]
    runs: u32,
    /// Override the scenario's duration, s.
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Campaign seed (64 bits): run i of seed s is the same wherever and however it runs.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output directory (created if missing).
    #[arg(long, default_value = "attmc-out")]
    out: PathBuf,
    /// Where to run.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    backend: Backend,
    /// GPU arithmetic precision.
    #[arg(long, value_enum, default_value_t = PrecisionArg::F32)]
    precision: PrecisionArg,
    /// Runs whose truth and sensor outputs are written in full to timeseries.csv
    /// (comma-separated indices; empty for none).
    #[arg(long, default_value = "0")]
    trace_runs: String,
    /// No progress or summary on stderr.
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

fn run(a: RunArgs) -> Result<(), CliError> {
    if a.runs == 0 {
        return Err(CliError::Input("--runs must be at least 1".into()));
    }
    let scenario = load_scenario(&a.scenario, a.duration)?;
    let traced = parse_trace_runs(&a.trace_runs, a.runs)?;
    // Every run's parameters must be drawable before any work starts.
    for r in 0..a.runs {
        scenario.instance(a.seed, r)?;
    }
    prepare_out_dir(&a.out)?;
    let gpu = open_gpu(a.backend)?;
    let mut campaign = Campaign::new(scenario.clone(), a.runs);
    campaign.seed = a.seed;
    campaign.precision = a.precision.precision();
    campaign.backend = if gpu.is_some() { CampaignBackend::Gpu } else { CampaignBackend::Cpu };
    if !a.quiet {
        let device = match &gpu {
            Some(g) => format!("GPU adapter {} ({})", g.report.name, campaign.precision),
            None => format!("backend cpu, f64 reference ({} threads)", rayon::current_num_threads()),
        };
        eprintln!(
            "attmc: {} — {} run(s) of {} s, seed {}, {device}",
            scenario.name, a.runs, scenario.duration_s, a.seed
        );
    }
    let t0 = std::time::Instant::now();
    let quiet = a.quiet;
    let total = a.runs;
    let out = campaign.run(gpu.as_ref(), |done| {
        if !quiet && total > 1 {
            eprint!("\r  {done}/{total} runs");
        }
    })?;
    let (stats, records) = (out.stats, out.records);
    if !a.quiet && a.runs > 1 {
        eprintln!();
    }

    // Everything is written under temporary names and renamed only once all succeeded.
    let mut files = Vec::new();
    let stats_path = a.out.join("stats.csv");
    let mut f = AtomicFile::create(&stats_path).map_err(io_err(&stats_path))?;
    output::write_stats(f.writer(), &stats).map_err(anyhow::Error::from)?;
    files.push(f);
    let runs_path = a.out.join("runs.csv");
    let mut f = AtomicFile::create(&runs_path).map_err(io_err(&runs_path))?;
    output::write_runs(f.writer(), &records, &scenario.dispersed_paths()).map_err(anyhow::Error::from)?;
    files.push(f);
    if !traced.is_empty() {
        let ts_path = a.out.join("timeseries.csv");
        let mut f = AtomicFile::create(&ts_path).map_err(io_err(&ts_path))?;
        {
            let n_heads = scenario.star_tracker.heads.len();
            let mut w = csv::Writer::from_writer(f.writer());
            w.write_record(output::timeseries_header(n_heads)).map_err(anyhow::Error::from)?;
            for &r in &traced {
                for (run, samples) in cpu::truth_runs(&scenario, a.seed, r..r + 1)? {
                    for s in &samples {
                        w.write_record(output::timeseries_row(run, s, n_heads))
                            .map_err(anyhow::Error::from)?;
                    }
                }
            }
            w.flush().map_err(anyhow::Error::from)?;
        }
        files.push(f);
    }
    for f in files {
        f.commit().map_err(|e| anyhow::anyhow!("{}: {e}", a.out.display()))?;
    }
    if !a.quiet {
        let secs = t0.elapsed().as_secs_f64();
        let steps = f64::from(a.runs) * f64::from(scenario.timing().steps);
        eprintln!(
            "  {secs:.2} s, {:.3e} instance-steps/s (truth, sensors and four estimators)",
            steps / secs
        );
        eprintln!(
            "  {:<5} {:>8} {:>14} {:>14} {:>12} {:>14} {:>14}",
            "", "diverged", "att rms mean\"", "att rms p95\"", "conv med s", "thesis mis\"", "mekf mis\""
        );
        for h in crate::campaign::headline(&records) {
            eprintln!(
                "  {:<5} {:>8} {:>14.3} {:>14.3} {:>12.1} {:>14.3} {:>14.3}",
                h.estimator,
                h.diverged,
                h.att_rms_mean_arcsec,
                h.att_rms_p95_arcsec,
                h.convergence_median_s,
                h.thesis_mis_rms_arcsec,
                h.mekf_mis_rms_arcsec
            );
        }
        eprintln!(
            "attmc: wrote stats.csv, runs.csv{} in {}",
            if traced.is_empty() { "" } else { ", timeseries.csv" },
            a.out.display()
        );
    }
    Ok(())
}
