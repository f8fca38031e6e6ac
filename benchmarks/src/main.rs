//! attmc throughput harness (first part): reference truth-and-sensor instance-steps per second on
//! one thread and on all threads, side by side in one run. Writes `benchmarks/results/truth.csv`.
//!
//! Usage: `cargo run --release -p attmc-benchmarks -- [--runs N] [--duration S]`.
//! The GPU pipeline and the estimators join this harness as they land.

use attmc::scenario::Scenario;
use attmc_reference::nalgebra::Vector3;
use attmc_reference::truth::{self, RunStreams};
use rayon::prelude::*;
use std::io::Write;
use std::time::Instant;

fn arg(args: &[String], name: &str, default: f64) -> f64 {
    args.windows(2).find(|w| w[0] == name).and_then(|w| w[1].parse().ok()).unwrap_or(default)
}

/// Advance every run for `steps` steps; returns a checksum so the work cannot be optimised away.
fn work(params: &[attmc_reference::InstanceParams], steps: u32, parallel: bool) -> f64 {
    let one = |(r, p): (usize, &attmc_reference::InstanceParams)| {
        let rng = RunStreams::new(1, r as u32);
        let mut s = truth::initial_state(p);
        let mut acc = 0.0;
        for _ in 0..steps {
            let u = truth::control_torque(p, &s, None);
            let m = truth::step(p, &mut s, &u, &rng);
            acc += m.gyro.map_or(0.0, |g: Vector3<f64>| g.x);
        }
        acc + s.q_bi.0[0]
    };
    if parallel {
        params.par_iter().enumerate().map(one).sum()
    } else {
        params.iter().enumerate().map(one).sum()
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let runs = arg(&args, "--runs", 64.0) as u32;
    let duration = arg(&args, "--duration", 60.0);
    let scenario = Scenario::load("thesis-case1")?;
    let steps = (duration / scenario.dt_s).round() as u32;
    let params: Vec<_> =
        (0..runs).map(|r| scenario.instance(1, r).map(|(p, _)| p)).collect::<Result<_, _>>()?;
    let threads = rayon::current_num_threads();
    std::fs::create_dir_all("benchmarks/results")?;
    let mut csv = std::fs::File::create("benchmarks/results/truth.csv")?;
    writeln!(csv, "backend,threads,instances,steps,seconds,instance_steps_per_s")?;
    println!("reference truth+sensors, thesis-case1, {runs} instances × {steps} steps");
    let mut rates = Vec::new();
    for (label, par, n_threads) in
        [("reference-1-thread", false, 1), ("reference-all-threads", true, threads)]
    {
        let t0 = Instant::now();
        let chk = work(&params, steps, par);
        let secs = t0.elapsed().as_secs_f64();
        let rate = f64::from(runs) * f64::from(steps) / secs;
        rates.push(rate);
        println!(
            "{label:<24} {n_threads:>2} threads  {secs:8.3} s  {rate:12.4e} instance-steps/s  (checksum {chk:.6})"
        );
        writeln!(csv, "{label},{n_threads},{runs},{steps},{secs},{rate}")?;
    }
    println!("all-threads / 1-thread: {:.2}×", rates[1] / rates[0]);
    Ok(())
}
