//! The `attmc` command line: a thin front end over the library.
//!
//! Exit codes: 0 success; 2 bad input (arguments, scenario, output directory); 1 anything else.

use crate::cpu;
use crate::gpu;
use crate::output::{self, AtomicFile};
use crate::scenario::{PRESETS, Scenario};
use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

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

fn run(a: RunArgs) -> Result<(), CliError> {
    if a.runs == 0 {
        return Err(CliError::Input("--runs must be at least 1".into()));
    }
    let mut scenario = Scenario::load(&a.scenario)?;
    if let Some(d) = a.duration {
        scenario.duration_s = d;
        scenario.validate(&format!("{} with --duration {d}", a.scenario)).map_err(|e| {
            CliError::Input(e.to_string().replace("`duration_s`", "`duration_s` (--duration)"))
        })?;
    }
    prepare_out_dir(&a.out)?;
    let n_heads = scenario.star_tracker.heads.len();
    eprintln!(
        "attmc: {} — {} run(s) of {} s on the CPU reference (truth and sensors; estimators and GPU come next), seed {}",
        scenario.name, a.runs, scenario.duration_s, a.seed
    );
    let dest = a.out.join("timeseries.csv");
    let mut file =
        AtomicFile::create(&dest).map_err(|e| CliError::Input(format!("{}: {e}", dest.display())))?;
    {
        let mut w = csv::Writer::from_writer(file.writer());
        w.write_record(output::timeseries_header(n_heads)).map_err(anyhow::Error::from)?;
        // Bounded memory: simulate a batch of runs in parallel, write it in run order.
        let batch = (rayon::current_num_threads() as u32 * 4).max(1);
        let mut start = 0;
        while start < a.runs {
            let end = (start + batch).min(a.runs);
            for (run, samples) in cpu::truth_runs(&scenario, a.seed, start..end)? {
                for s in &samples {
                    w.write_record(output::timeseries_row(run, s, n_heads)).map_err(anyhow::Error::from)?;
                }
            }
            start = end;
        }
        w.flush().map_err(anyhow::Error::from)?;
    }
    file.commit().map_err(|e| anyhow::anyhow!("{}: {e}", dest.display()))?;
    eprintln!("attmc: wrote {}", dest.display());
    Ok(())
}
