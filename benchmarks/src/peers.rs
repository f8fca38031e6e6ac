//! Peer programs (benchmarks/peers/*.py) run as child processes on the same machine: each
//! prints one JSON line with its throughput.

use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// Run `python script args…` and parse its last stdout line as JSON; an error says why (no
/// interpreter, the script failed with its stderr tail, or no JSON).
pub fn run(python: &str, script: &str, args: &[String]) -> anyhow::Result<Value> {
    // A bare name (python3) is looked up on PATH; a path must exist.
    if python.contains('/') && !Path::new(python).exists() {
        anyhow::bail!(
            "{python} not found: create it with `python3 -m venv benchmarks/peers/.venv && \
             benchmarks/peers/.venv/bin/pip install -r benchmarks/peers/requirements.txt`"
        );
    }
    let out = Command::new(python)
        .arg(script)
        .args(args)
        .output()
        .map_err(|e| anyhow::anyhow!("{python} {script}: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(8).collect();
        anyhow::bail!(
            "{script} failed ({}): {}",
            out.status,
            tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().rev().find(|l| l.trim_start().starts_with('{'));
    let line = line.ok_or_else(|| anyhow::anyhow!("{script} printed no JSON line"))?;
    Ok(serde_json::from_str(line)?)
}

/// A number from the peer's JSON.
pub fn num(v: &Value, key: &str) -> anyhow::Result<f64> {
    v.get(key).and_then(Value::as_f64).ok_or_else(|| anyhow::anyhow!("peer JSON has no number {key}: {v}"))
}

/// A string from the peer's JSON ("" when absent).
pub fn text(v: &Value, key: &str) -> String {
    match v.get(key) {
        Some(Value::String(s)) => s.clone(),
        Some(x) => x.to_string(),
        None => String::new(),
    }
}
