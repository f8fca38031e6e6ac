//! The `attmc` command line: a thin front end over the library.
//!
//! Exit codes: 0 success; 2 bad input (arguments, scenario, output directory); 130 stopped by
//! SIGINT or SIGTERM; 1 anything else.

mod args;
mod run;
mod study;

use crate::backend::{Backend, Resolved, Workload};
use crate::gpu;
use crate::scenario::{PRESETS, Scenario};
use args::{MergeArgs, ReplayArgs, RunArgs, SweepArgs, ValidateArgs};
use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::path::Path;

const VALIDATE_EXIT_CODES: &str = "Exit codes:\n  0    GPU and reference agree within tolerance\n  1    they do not, or another failure\n  2    bad input: arguments, scenario file\n  130  stopped by SIGINT or SIGTERM";
const EXIT_CODES: &str = "Exit codes:\n  0    success\n  2    bad input: arguments, scenario file, output directory\n  130  stopped by SIGINT or SIGTERM (a run checkpoints its finished blocks and prints how to resume)\n  1    any other failure";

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

/// A CLI failure and its exit code.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: exit code 2.
    #[error("{0}")]
    Input(String),
    /// Anything else: exit code 1.
    #[error(transparent)]
    Other(#[from] anyhow::Error),
    /// Stopped by SIGINT or SIGTERM: exit code 130.
    #[error("{0}")]
    Interrupted(String),
}

impl CliError {
    /// The documented exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) => 2,
            CliError::Other(_) => 1,
            CliError::Interrupted(_) => 130,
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
            crate::campaign::CampaignError::Interrupted => {
                CliError::Interrupted("interrupted; nothing was written".into())
            }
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
        Command::Run(a) => run::run(a),
        Command::Validate(a) => study::validate(a),
        Command::Sweep(a) => study::sweep(a),
        Command::Replay(a) => study::replay(a),
        Command::Merge(a) => run::merge(a),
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

/// Make `dir` ready for a new result and lock it (the lock is held until the guard drops):
/// never `/`; a new or empty directory as it is; an earlier attmc result replaced (its files
/// removed first) when it is the same campaign (`same`) or with `force`; anything else refused.
pub(crate) fn claim_out_dir(
    dir: &Path,
    force: bool,
    same: impl Fn(&Path) -> bool,
) -> Result<crate::output::claim::DirLock, CliError> {
    use crate::output::claim::{Holds, holds, is_root, lock, remove_result};
    let d = dir.display();
    if is_root(dir) {
        return Err(CliError::Input(format!("--out {d}: refusing to write into the root directory")));
    }
    // Looked at before anything is created (a refused directory is left as it was), and again
    // under the lock, which another writer may have taken in between.
    let foreign = |was: &Holds| match was {
        Holds::Foreign(p) => Err(CliError::Input(format!(
            "--out {d}: holds {}, which attmc did not write; choose a new or empty directory",
            p.display()
        ))),
        _ => Ok(()),
    };
    foreign(&holds(dir).map_err(CliError::Input)?)?;
    prepare_out_dir(dir)?;
    let guard = lock(dir).map_err(CliError::Input)?;
    let was = holds(dir).map_err(CliError::Input)?;
    foreign(&was)?;
    if let Holds::Result { kind, files } = was {
        if !(force || same(dir)) {
            return Err(CliError::Input(format!(
                "--out {d}: holds the result of an earlier `attmc {kind}` ({d}/manifest.json); choose a new directory, or add --force to replace it"
            )));
        }
        remove_result(dir, &files).map_err(|e| CliError::Other(anyhow::anyhow!(e)))?;
    }
    Ok(guard)
}

/// Resolve a backend choice; a GPU that cannot be had is an error saying how to get one or to
/// run on the CPU, and `auto`'s note (why it took a software adapter or passed it over) goes to stderr.
fn resolve(backend: Backend, work: &Workload) -> Result<Resolved, CliError> {
    let r = backend.resolve(work).map_err(|e| match e {
        crate::campaign::CampaignError::Gpu(g) => {
            CliError::Other(anyhow::anyhow!("{g}; or run on the CPU reference with --backend cpu"))
        }
        other => other.into(),
    })?;
    if let Some(note) = &r.note {
        eprintln!("attmc: {note}");
    }
    Ok(r)
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> CliError + '_ {
    move |e| CliError::Other(anyhow::anyhow!("{}: {e}", path.display()))
}

/// The scenario `name` with `--duration`, then `--set` in order, then `--estimators` applied.
fn load_scenario(
    name: &str,
    duration: Option<f64>,
    set: &[String],
    estimators: Option<&str>,
) -> Result<Scenario, CliError> {
    let scenario = load_scenario_set(name, duration, set)?;
    Ok(match estimators {
        Some(list) => scenario.with_estimators(list)?,
        None => scenario,
    })
}

/// A preset or file with `--duration` and then every `--set` applied, checked once with all of
/// them in (so `--duration 0.5 --set log_interval_s=0.1` is the file with both edited).
fn load_scenario_set(name: &str, duration: Option<f64>, set: &[String]) -> Result<Scenario, CliError> {
    let mut scenario = Scenario::load(name)?;
    let Some(d) = duration else {
        return Ok(scenario.with_settings(set)?);
    };
    scenario.duration_s = d;
    let checked = if set.is_empty() {
        scenario.validate(&format!("{name} with --duration {d}")).map(|()| scenario)
    } else {
        scenario.with_settings(set)
    };
    checked.map_err(|e| CliError::Input(e.to_string().replace("`duration_s`", "`duration_s` (--duration)")))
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

fn input_err(e: crate::campaign::JobError) -> CliError {
    match e {
        crate::campaign::JobError::Input(m) => CliError::Input(m),
        crate::campaign::JobError::Campaign(c) => c.into(),
        crate::campaign::JobError::Io(m) => CliError::Other(anyhow::anyhow!(m)),
        e @ crate::campaign::JobError::Interrupted { .. } => CliError::Interrupted(e.to_string()),
    }
}

/// SIGINT and SIGTERM ask the running campaign to stop ([`crate::campaign::request_stop`]): a
/// run checkpoints its finished blocks and says how to resume (exit 130). A second signal ends
/// the process at once.
pub fn install_signal_handlers() {
    #[cfg(unix)]
    {
        extern "C" fn on_signal(_: libc::c_int) {
            if crate::campaign::stop_requested() {
                // SAFETY: _exit is async-signal-safe.
                unsafe { libc::_exit(130) };
            }
            crate::campaign::request_stop();
        }
        let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        // SAFETY: installing a handler that only touches an atomic and calls _exit.
        unsafe {
            libc::signal(libc::SIGINT, handler);
            libc::signal(libc::SIGTERM, handler);
        }
    }
}
