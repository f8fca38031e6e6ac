//! A campaign directory's checkpoint and result files: what identifies a campaign (so parts
//! of one can be checked and merged), its shards, and its statistics stored exactly
//! (`state.json` while it runs, `campaign.json` when finished).

use super::{Backend, CampaignError, EnsembleStats};
use crate::output::AtomicFile;
use crate::scenario::Scenario;
use attmc_reference::metrics::{MetricStats, Moments, QuantileSketch, sketch_key};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Version of the `state.json` / `campaign.json` format (4: a leading digest, signed quantile
/// sketches in the statistics, per-slot exclusion counts with the controller's, 66 metric
/// columns, runs.csv with the chosen estimators' and `control_*` columns).
pub const STATE_FORMAT: u32 = 4;
/// Checkpoint directory inside an output directory, present while a campaign is unfinished.
pub const PARTIAL_DIR: &str = ".attmc-partial";
/// The exact statistics of a finished campaign (or shard).
pub const CAMPAIGN_FILE: &str = "campaign.json";

/// What must match for two campaign parts to be parts of one campaign.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Identity {
    /// Format version ([`STATE_FORMAT`]).
    pub format: u32,
    /// The scenario, as normalised TOML (duration overrides applied).
    pub scenario_toml: String,
    /// Campaign seed.
    pub seed: u64,
    /// Runs of the whole campaign (all shards).
    pub runs: u32,
    /// `gpu` or `cpu`.
    pub backend: String,
    /// `f32` or `f64` (always `f64` on the CPU).
    pub precision: String,
    /// Runs per checkpointed block (the order statistics are merged in depends on it).
    pub block_runs: u32,
}

impl Identity {
    /// The scenario it names.
    pub fn scenario(&self) -> Result<Scenario, crate::scenario::ScenarioError> {
        Scenario::from_toml_str(&self.scenario_toml, "campaign.json scenario")
    }

    /// The backend it names.
    pub fn backend(&self) -> Backend {
        if Backend::from_name(&self.backend) == Some(Backend::Gpu) { Backend::Gpu } else { Backend::Cpu }
    }

    /// The precision it names.
    pub fn precision(&self) -> attmc_shaders::Precision {
        if self.precision == "f64" { attmc_shaders::Precision::F64 } else { attmc_shaders::Precision::F32 }
    }

    /// Run indices of shard `i` of `n`: [i N / n, (i + 1) N / n).
    pub fn shard_range(&self, shard: Shard) -> std::ops::Range<u32> {
        shard.range(self.runs)
    }
}

/// Shard `index` of `count` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard.
    pub index: u32,
    /// Of how many.
    pub count: u32,
}

impl Shard {
    /// The whole campaign.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parse `i/n` (0 ≤ i < n).
    /// This shard's runs of a campaign of `runs`.
    pub fn range(self, runs: u32) -> std::ops::Range<u32> {
        let n = u64::from(runs);
        let lo = n * u64::from(self.index) / u64::from(self.count);
        let hi = n * u64::from(self.index + 1) / u64::from(self.count);
        lo as u32..hi as u32
    }

    pub fn parse(text: &str) -> Result<Shard, String> {
        let bad = || format!("--shard `{text}`: expected i/n with 0 <= i < n, e.g. 0/4");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (u32, u32) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// One metric cell as stored: `null` when it holds no value; the bit pattern of its one value
/// when it holds exactly what `MetricStats::push` of that value makes (every cell of a
/// one-run campaign on the CPU: a third of the size); else the moments as f64 bit patterns,
/// then the quantile sketch's occupied buckets as (key − previous key, count) pairs, flattened
/// (the first key from 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
enum Cell {
    Empty,
    One(u64),
    Full(u64, u64, u64, u64, u64, u64, Vec<u64>),
}

impl Cell {
    /// The cell of `m`, in its shortest exact form.
    fn of(m: &MetricStats) -> Cell {
        if *m == MetricStats::default() {
            return Cell::Empty;
        }
        let mo = &m.moments;
        let mut one = MetricStats::default();
        one.push(mo.mean);
        if mo.count == 1 && one == *m && mo.mean.to_bits() == one.moments.mean.to_bits() {
            return Cell::One(mo.mean.to_bits());
        }
        let mut prev = 0;
        let mut bins = Vec::with_capacity(2 * m.hist.bins.len());
        for &(key, count) in &m.hist.bins {
            bins.extend([u64::from(key - prev), count]);
            prev = key;
        }
        Cell::Full(
            mo.count,
            mo.mean.to_bits(),
            mo.m2.to_bits(),
            mo.min.to_bits(),
            mo.max.to_bits(),
            mo.sum_sq.to_bits(),
            bins,
        )
    }
}

/// [`EnsembleStats`] stored exactly (f64 as bit patterns, so NaN and ±∞ survive).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredStats {
    times_s: Vec<u64>,
    excluded: [u64; attmc_reference::bank::SLOTS],
    runs: u64,
    /// Per logged time, per metric.
    cells: Vec<Vec<Cell>>,
}

impl From<&EnsembleStats> for StoredStats {
    fn from(s: &EnsembleStats) -> Self {
        StoredStats {
            times_s: s.times_s.iter().map(|t| t.to_bits()).collect(),
            excluded: s.excluded,
            runs: s.runs,
            cells: s.stats.iter().map(|row| row.iter().map(Cell::of).collect()).collect(),
        }
    }
}

impl StoredStats {
    /// The statistics back, or why the stored form is malformed.
    pub fn to_stats(&self) -> Result<EnsembleStats, String> {
        let mut out = EnsembleStats::new(self.times_s.iter().map(|b| f64::from_bits(*b)).collect());
        if self.cells.len() != out.stats.len() {
            return Err("statistics: wrong number of logged times".into());
        }
        for (row, cells) in out.stats.iter_mut().zip(&self.cells) {
            if cells.len() != row.len() {
                return Err("statistics: wrong number of metrics".into());
            }
            for (m, cell) in row.iter_mut().zip(cells) {
                let (count, mean, m2, min, max, sum_sq, bins) = match cell {
                    Cell::Empty => continue,
                    Cell::One(bits) => {
                        let x = f64::from_bits(*bits);
                        if !x.is_finite() {
                            return Err("statistics: a cell's one value is not finite".into());
                        }
                        m.push(x);
                        continue;
                    }
                    Cell::Full(count, mean, m2, min, max, sum_sq, bins) => {
                        (count, mean, m2, min, max, sum_sq, bins)
                    }
                };
                let f = f64::from_bits;
                m.moments = Moments {
                    count: *count,
                    mean: f(*mean),
                    m2: f(*m2),
                    min: f(*min),
                    max: f(*max),
                    sum_sq: f(*sum_sq),
                };
                if bins.len() % 2 != 0 {
                    return Err(
                        "statistics: a quantile sketch of (gap, count) pairs has an odd length".into()
                    );
                }
                let top = u64::from(sketch_key(f64::MAX));
                let mut key = 0u64;
                let mut total = 0u64;
                let mut h = QuantileSketch { bins: Vec::with_capacity(bins.len() / 2) };
                let bad = || "statistics: quantile sketch out of order or out of range".to_string();
                for (i, pair) in bins.chunks(2).enumerate() {
                    key = key.checked_add(pair[0]).ok_or_else(bad)?;
                    total = total.checked_add(pair[1]).ok_or_else(bad)?;
                    if (i > 0 && pair[0] == 0) || key > top || pair[1] == 0 {
                        return Err(bad());
                    }
                    h.bins.push((key as u32, pair[1]));
                }
                if total != *count {
                    return Err(format!(
                        "statistics: a quantile sketch counts {total} values, its moments {count}"
                    ));
                }
                if *count > 0
                    && (m.moments.min.is_nan() || m.moments.max.is_nan() || m.moments.min > m.moments.max)
                {
                    return Err("statistics: a minimum above its maximum, or not a number".into());
                }
                m.hist = h;
            }
        }
        out.excluded = self.excluded;
        out.runs = self.runs;
        Ok(out)
    }
}

/// A campaign directory's progress (the checkpoint) or, once `complete`, its result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Which campaign.
    pub identity: Identity,
    /// Which part of it.
    pub shard: Shard,
    /// Blocks finished (their runs are in the runs file, their statistics below).
    pub blocks_done: u32,
    /// Bytes of the runs file that hold those blocks (a resumed run cuts the rest off).
    pub runs_bytes: u64,
    /// All blocks done and the outputs written.
    pub complete: bool,
    /// Where it ran (adapter name or reference threads).
    pub device: String,
    /// When the campaign was first started (RFC 3339).
    pub started: String,
    /// Seconds spent running blocks, summed over every (resumed) invocation.
    pub compute_s: f64,
    /// The `--set PATH=VALUE` overrides the scenario was made with, in order (the identity's
    /// scenario already holds them; kept for the manifest).
    #[serde(default)]
    pub overrides: Vec<String>,
    /// The runs whose traces go to timeseries.csv (`--trace-runs`; `None`: none given).
    pub trace_runs: Option<Vec<u32>>,
    /// Every how many steps a traced run's rows are written (`--trace-every`; 1: every step).
    pub trace_every: u32,
    /// The statistics of the finished blocks.
    pub stats: StoredStats,
}

/// Problems with a campaign directory.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// Bad input (a directory that is not what it should be): exit code 2.
    #[error("{0}")]
    Input(String),
    /// The campaign itself failed.
    #[error(transparent)]
    Campaign(#[from] CampaignError),
    /// Reading or writing failed.
    #[error("{0}")]
    Io(String),
    /// A stop was requested: the finished blocks are checkpointed, the rest can be resumed.
    #[error("interrupted with {blocks_done} of {blocks} blocks checkpointed")]
    Interrupted {
        /// Blocks in the checkpoint.
        blocks_done: u32,
        /// Blocks of the shard.
        blocks: u32,
    },
}

pub(super) fn io(path: &Path) -> impl Fn(std::io::Error) -> JobError + '_ {
    move |e| JobError::Io(format!("{}: {e}", path.display()))
}

/// How every state file begins: `{"digest":"` then 16 hex digits and `",`.
const DIGEST_OPEN: &str = "{\"digest\":\"";
/// Length of that opening with its digits, quote and comma.
const DIGEST_LEN: usize = DIGEST_OPEN.len() + 16 + 2;

/// FNV-1a (64 bits) of a state file's text without its digest field: a hand edit, a torn or
/// damaged file changes it (a check of integrity, not of authorship).
fn digest(body: &str) -> u64 {
    body.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// Write a [`State`] (`state.json` or `campaign.json`) atomically, its digest first.
pub fn write_state(path: &Path, st: &State) -> Result<(), JobError> {
    let body = serde_json::to_string(st).map_err(|e| JobError::Io(format!("{}: {e}", path.display())))?;
    let mut f = AtomicFile::create(path).map_err(io(path))?;
    let w = f.writer();
    write!(w, "{DIGEST_OPEN}{:016x}\",{}", digest(&body), &body[1..]).map_err(io(path))?;
    f.commit().map_err(io(path))
}

/// Read a [`State`] from `path`: its digest checked, then its format, then every field.
pub fn read_state(path: &Path) -> Result<State, JobError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| JobError::Input(format!("{}: cannot read: {e}", path.display())))?;
    let sealed = text.starts_with(DIGEST_OPEN)
        && text.len() > DIGEST_LEN
        && text.as_bytes()[DIGEST_LEN - 2..DIGEST_LEN] == *b"\",";
    if !sealed {
        // A state of an earlier format has no digest: say which format it is.
        parse_state(&text, path)?;
        return Err(JobError::Input(format!(
            "{}: not an attmc campaign state (it does not begin with its digest)",
            path.display()
        )));
    }
    let body = format!("{{{}", &text[DIGEST_LEN..]);
    let stored = u64::from_str_radix(&text[DIGEST_OPEN.len()..DIGEST_LEN - 2], 16).ok();
    if stored != Some(digest(&body)) {
        return Err(JobError::Input(format!(
            "{}: its digest does not match its contents: the file was changed after attmc wrote it \
             (by hand, or damaged); an edited checkpoint cannot be trusted: run the campaign again",
            path.display()
        )));
    }
    parse_state(&body, path)
}

/// A state from its JSON (the digest removed), every field checked.
fn parse_state(text: &str, path: &Path) -> Result<State, JobError> {
    // The format first: a state of another format may not parse as this one.
    let format = serde_json::from_str::<serde_json::Value>(text)
        .ok()
        .and_then(|v| v.get("identity")?.get("format")?.as_u64());
    if let Some(f) = format.filter(|&f| f != u64::from(STATE_FORMAT)) {
        return Err(JobError::Input(format!(
            "{}: format {f} (this attmc reads format {STATE_FORMAT}; finish it with the attmc that wrote it)",
            path.display()
        )));
    }
    let st: State = serde_json::from_str(text)
        .map_err(|e| JobError::Input(format!("{}: not an attmc campaign state: {e}", path.display())))?;
    if st.identity.format != STATE_FORMAT {
        return Err(JobError::Input(format!(
            "{}: format {} (this attmc reads format {STATE_FORMAT})",
            path.display(),
            st.identity.format
        )));
    }
    let bad = |field: &str, why: String| JobError::Input(format!("{}: `{field}` {why}", path.display()));
    let id = &st.identity;
    if id.block_runs == 0 {
        return Err(bad("identity.block_runs", "is 0; a block holds at least one run".into()));
    }
    if id.runs == 0 {
        return Err(bad("identity.runs", "is 0; a campaign has at least one run".into()));
    }
    if st.shard.count == 0 || st.shard.index >= st.shard.count {
        return Err(bad(
            "shard",
            format!("{}/{} is not a shard i/n with i < n", st.shard.index, st.shard.count),
        ));
    }
    if Backend::from_name(&id.backend).is_none_or(|b| b == Backend::Auto) {
        return Err(bad("identity.backend", format!("`{}` is not `cpu` or `gpu`", id.backend)));
    }
    if !["f32", "f64"].contains(&id.precision.as_str()) {
        return Err(bad("identity.precision", format!("`{}` is not `f32` or `f64`", id.precision)));
    }
    if st.trace_every == 0 {
        return Err(bad("trace_every", "is 0; a trace keeps every step (1) or every n-th".into()));
    }
    if let Some(r) = st.trace_runs.iter().flatten().find(|&&r| r >= id.runs) {
        return Err(bad("trace_runs", format!("names run {r}, not in 0..{}", id.runs)));
    }
    if let Err(e) = st.stats.to_stats() {
        return Err(bad("stats", e));
    }
    let blocks = id.shard_range(st.shard).len().div_ceil(id.block_runs as usize);
    if st.blocks_done as usize > blocks {
        return Err(bad(
            "blocks_done",
            format!("is {}, more than the shard's {blocks} blocks", st.blocks_done),
        ));
    }
    Ok(st)
}

/// The checkpoint of an unfinished campaign in `dir`, if there is one.
pub fn checkpoint(dir: &Path) -> Option<PathBuf> {
    let p = dir.join(PARTIAL_DIR).join("state.json");
    p.exists().then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> State {
        let s = Scenario::load("thesis-case1").unwrap();
        let mut c = crate::Campaign::new(s, 6);
        c.backend = Backend::Cpu;
        let job = crate::Job::new(c, 6, Shard::WHOLE, 2, PathBuf::from("unused"));
        let mut stats = EnsembleStats::new(vec![1.0, 2.0]);
        stats.stats[0][0].push(3.5);
        stats.stats[0][0].push(3.5);
        stats.stats[1][0].push(2.0e7);
        stats.stats[1][1].push(-4.25);
        State {
            identity: job.identity,
            shard: Shard::WHOLE,
            blocks_done: 1,
            runs_bytes: 10,
            complete: false,
            device: "reference".into(),
            started: "2026-12-17T00:00:00Z".into(),
            compute_s: 0.1 + 0.2,
            overrides: vec![],
            trace_runs: Some(vec![3]),
            trace_every: 10,
            stats: (&stats).into(),
        }
    }

    #[test]
    fn a_state_reads_back_unchanged_and_an_edit_breaks_its_digest() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("state.json");
        let st = state();
        write_state(&p, &st).unwrap();
        assert_eq!(read_state(&p).unwrap(), st);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with(DIGEST_OPEN));
        std::fs::write(&p, text.replace("\"blocks_done\":1", "\"blocks_done\":2")).unwrap();
        assert!(read_state(&p).unwrap_err().to_string().contains("digest does not match"));
    }

    #[test]
    fn a_state_without_a_digest_is_refused_saying_its_format() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("state.json");
        let body = serde_json::to_string(&state()).unwrap();
        std::fs::write(&p, body.replace("\"format\":4", "\"format\":3")).unwrap();
        assert!(read_state(&p).unwrap_err().to_string().contains("format 3 (this attmc reads format 4"));
        std::fs::write(&p, &body).unwrap();
        assert!(read_state(&p).unwrap_err().to_string().contains("does not begin with its digest"));
    }

    #[test]
    fn behind_the_digest_every_field_is_checked() {
        let body = serde_json::to_string(&state()).unwrap();
        let p = Path::new("state.json");
        assert!(parse_state(&body, p).is_ok());
        for (from, to, field) in [
            ("\"block_runs\":2", "\"block_runs\":0", "identity.block_runs"),
            ("\"runs\":6", "\"runs\":0", "identity.runs"),
            ("\"blocks_done\":1", "\"blocks_done\":9", "blocks_done"),
            ("\"backend\":\"cpu\"", "\"backend\":\"tpu\"", "identity.backend"),
            ("\"trace_runs\":[3]", "\"trace_runs\":[30]", "trace_runs"),
            ("\"trace_every\":10", "\"trace_every\":0", "trace_every"),
            ("\"format\":4", "\"format\":3", "format 3"),
        ] {
            assert!(body.contains(from), "{from}");
            let why = parse_state(&body.replace(from, to), p).unwrap_err().to_string();
            assert!(why.contains(field), "{to}: {why}");
        }
        // A sketch whose counts disagree with its moments, or out of order.
        let k = sketch_key(3.5);
        let cell = format!(",[{k},2]]");
        assert!(body.contains(&cell), "{cell}");
        let why = parse_state(&body.replace(&cell, &format!(",[{k},3]]")), p).unwrap_err().to_string();
        assert!(why.contains("counts 3 values, its moments 2"), "{why}");
        let why = parse_state(&body.replace(&cell, &format!(",[{k},1,0,1]]")), p).unwrap_err().to_string();
        assert!(why.contains("out of order"), "{why}");
        // A cell of one value is stored as its bit pattern alone, and must be finite.
        let one = format!(",{},", (-4.25f64).to_bits());
        assert!(body.contains(&one), "{one}");
        let why = parse_state(&body.replace(&one, &format!(",{},", f64::NAN.to_bits())), p)
            .unwrap_err()
            .to_string();
        assert!(why.contains("not finite"), "{why}");
    }
}
