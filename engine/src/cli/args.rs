//! The command line's arguments (clap derive), one struct per subcommand.

use crate::backend::Backend;
use std::path::PathBuf;

/// GPU arithmetic precision.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(super) enum PrecisionArg {
    /// 32-bit floats.
    F32,
    /// 64-bit floats (adapters with SHADER_F64).
    F64,
}

impl PrecisionArg {
    pub(super) fn precision(self) -> attmc_shaders::Precision {
        match self {
            PrecisionArg::F32 => attmc_shaders::Precision::F32,
            PrecisionArg::F64 => attmc_shaders::Precision::F64,
        }
    }
}

#[derive(clap::Args, Debug)]
pub(super) struct ValidateArgs {
    /// Preset name or TOML scenario file.
    #[arg(long, default_value = "thesis-case1")]
    pub(super) scenario: String,
    /// Number of Monte Carlo runs.
    #[arg(long, default_value_t = 16)]
    pub(super) runs: u32,
    /// Override the scenario's duration, s.
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
    pub(super) duration: f64,
    /// The estimators to run, a comma list of kf, ekf, mekf, smo (overrides the scenario's
    /// estimators.run; only these are computed and written) [default: the scenario's].
    #[arg(long, value_name = "LIST")]
    pub(super) estimators: Option<String>,
    /// Override one scenario field, PATH=VALUE (repeatable, applied in order): PATH as in
    /// `sweep --param` (a unique suffix is enough; `[i]` for one element), VALUE a TOML value
    /// (`5`, `false`, `[1, 2, 3]`, `"mekf"`; a bare word is a string). Checked like the file;
    /// recorded in manifest.json.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub(super) set: Vec<String>,
    /// Campaign seed.
    #[arg(long, default_value_t = 1)]
    pub(super) seed: u64,
    /// GPU precision (tolerances differ: see `attmc::validate`).
    #[arg(long, value_enum, default_value_t = PrecisionArg::F64)]
    pub(super) precision: PrecisionArg,
}

#[derive(clap::Args, Debug)]
pub(super) struct RunArgs {
    /// Preset name or TOML scenario file [default: thesis-case1].
    #[arg(long)]
    pub(super) scenario: Option<String>,
    /// Number of Monte Carlo runs of the whole campaign (all shards) [default: 1].
    #[arg(long)]
    pub(super) runs: Option<u32>,
    /// Override the scenario's duration, s.
    #[arg(long, allow_negative_numbers = true)]
    pub(super) duration: Option<f64>,
    /// The estimators to run, a comma list of kf, ekf, mekf, smo (overrides the scenario's
    /// estimators.run; only these are computed and written) [default: the scenario's; on --resume, the checkpoint's].
    #[arg(long, value_name = "LIST")]
    pub(super) estimators: Option<String>,
    /// Override one scenario field, PATH=VALUE (repeatable, applied in order): PATH as in
    /// `sweep --param` (a unique suffix is enough; `[i]` for one element), VALUE a TOML value
    /// (`5`, `false`, `[1, 2, 3]`, `"mekf"`; a bare word is a string). Checked like the file;
    /// recorded in manifest.json.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub(super) set: Vec<String>,
    /// Campaign seed (64 bits): run i of seed s is the same wherever and however it runs [default: 1].
    #[arg(long)]
    pub(super) seed: Option<u64>,
    /// Output directory (created if missing).
    #[arg(long, default_value = "attmc-out")]
    pub(super) out: PathBuf,
    /// Where to run [default: auto].
    #[arg(long, value_enum)]
    pub(super) backend: Option<Backend>,
    /// GPU arithmetic precision [default: f32].
    #[arg(long, value_enum)]
    pub(super) precision: Option<PrecisionArg>,
    /// Runs whose full per-step traces (truth, sensor outputs, control, every estimator's
    /// estimate) are written to timeseries.csv, computed on the backend the campaign runs on
    /// (comma-separated indices, e.g. 0,3; a trace of an hour at 10 Hz is 88 MB a run)
    /// [default: none; on --resume, the checkpoint's].
    #[arg(long)]
    pub(super) trace_runs: Option<String>,
    /// Write every N-th step of the traced runs (10 with dt 0.1 s: one row per second)
    /// [default: 1, every step; on --resume, the checkpoint's].
    #[arg(long, value_name = "N")]
    pub(super) trace_every: Option<u32>,
    /// Table formats: csv, or csv,parquet to write each table also as Apache Parquet (the
    /// same columns; pandas, polars and MATLAB's parquetread read it) [default: csv].
    #[arg(long, value_name = "LIST", default_value = "csv")]
    pub(super) format: String,
    /// Run only shard i of n (0-based): runs [i N / n, (i + 1) N / n); `attmc merge` combines
    /// the shards' directories.
    #[arg(long, value_name = "I/N")]
    pub(super) shard: Option<String>,
    /// Runs per checkpointed block (a kill or Ctrl-C loses at most one block) [default: on the
    /// CPU about 10 s of work, 10^6 instance-steps (1 to 1024 runs); 65536 on a GPU].
    #[arg(long)]
    pub(super) block_runs: Option<u32>,
    /// Replace an earlier attmc result in the output directory (only the files it wrote; a
    /// directory holding anything else is never written into).
    #[arg(long, conflicts_with = "resume")]
    pub(super) force: bool,
    /// Finish the unfinished campaign in DIR (its checkpoint gives every setting; options
    /// given as well must agree with it).
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    pub(super) resume: Option<PathBuf>,
    /// No progress or summary on stderr.
    #[arg(long)]
    pub(super) quiet: bool,
}

#[derive(clap::Args, Debug)]
pub(super) struct SweepArgs {
    /// Preset name or TOML scenario file.
    #[arg(long, default_value = "thesis-case1")]
    pub(super) scenario: String,
    /// A swept parameter: PATH=LO:HI:N (N values from LO to HI), PATH=V1,V2,.. or, with
    /// --lhs, PATH=LO:HI. PATH is a scenario field (a unique suffix is enough:
    /// smo.switching_gain); an array field without [i] gets the value in every element.
    #[arg(long = "param", value_name = "PATH=SPEC", required = true)]
    pub(super) params: Vec<String>,
    /// Latin hypercube of this many points over the --param ranges instead of their grid.
    #[arg(long, value_name = "POINTS")]
    pub(super) lhs: Option<u32>,
    /// Monte Carlo runs per point (point p's run m uses run m's random streams: common random
    /// numbers across points).
    #[arg(long, default_value_t = 16)]
    pub(super) runs: u32,
    /// Override the scenario's duration, s.
    #[arg(long, allow_negative_numbers = true)]
    pub(super) duration: Option<f64>,
    /// The estimators to run, a comma list of kf, ekf, mekf, smo (overrides the scenario's
    /// estimators.run; only these are computed and written) [default: smo alone (and the estimator in the loop) when every --param is an estimators.smo field and the scenario runs all four, else the scenario's].
    #[arg(long, value_name = "LIST")]
    pub(super) estimators: Option<String>,
    /// Override one scenario field, PATH=VALUE (repeatable, applied in order): PATH as in
    /// `sweep --param` (a unique suffix is enough; `[i]` for one element), VALUE a TOML value
    /// (`5`, `false`, `[1, 2, 3]`, `"mekf"`; a bare word is a string). Checked like the file;
    /// recorded in manifest.json.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub(super) set: Vec<String>,
    /// Campaign seed.
    #[arg(long, default_value_t = 1)]
    pub(super) seed: u64,
    /// The estimator whose figures rank the points.
    #[arg(long, value_enum, default_value_t = EstimatorArg::Smo)]
    pub(super) estimator: EstimatorArg,
    /// Output directory (created if missing).
    #[arg(long, default_value = "attmc-sweep")]
    pub(super) out: PathBuf,
    /// Where to run.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub(super) backend: Backend,
    /// GPU arithmetic precision.
    #[arg(long, value_enum, default_value_t = PrecisionArg::F32)]
    pub(super) precision: PrecisionArg,
    /// Table formats: csv, or csv,parquet to write each table also as Apache Parquet (the
    /// same columns; pandas, polars and MATLAB's parquetread read it) [default: csv].
    #[arg(long, value_name = "LIST", default_value = "csv")]
    pub(super) format: String,
    /// Replace an earlier attmc result in the output directory (only the files it wrote; a
    /// directory holding anything else is never written into).
    #[arg(long)]
    pub(super) force: bool,
    /// No progress or summary on stderr.
    #[arg(long)]
    pub(super) quiet: bool,
}

/// An estimator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(super) enum EstimatorArg {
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
    pub(super) fn index(self) -> usize {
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
pub(super) struct ReplayArgs {
    /// Which run of the campaign.
    #[arg(long)]
    pub(super) run: u32,
    /// A finished campaign's output directory.
    pub(super) dir: PathBuf,
    /// Where to write the per-step trace [default: DIR/replay/run-I.csv].
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Replay only these estimators, a comma list of kf, ekf, mekf, smo (among those the
    /// campaign ran, and the one in its loop) [default: the campaign's].
    #[arg(long, value_name = "LIST")]
    pub(super) estimators: Option<String>,
}

#[derive(clap::Args, Debug)]
pub(super) struct MergeArgs {
    /// The shards' output directories (every shard of one campaign, any order).
    #[arg(required = true)]
    pub(super) dirs: Vec<PathBuf>,
    /// Output directory of the merged campaign.
    #[arg(long, default_value = "attmc-merged")]
    pub(super) out: PathBuf,
    /// Table formats: csv, or csv,parquet to write each table also as Apache Parquet (the
    /// same columns; pandas, polars and MATLAB's parquetread read it) [default: csv].
    #[arg(long, value_name = "LIST", default_value = "csv")]
    pub(super) format: String,
    /// Replace an earlier attmc result in the output directory (only the files it wrote; a
    /// directory holding anything else is never written into).
    #[arg(long)]
    pub(super) force: bool,
    /// No summary on stderr.
    #[arg(long)]
    pub(super) quiet: bool,
}
