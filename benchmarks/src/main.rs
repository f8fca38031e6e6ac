//! attmc throughput harness (first part): instance-steps per second of the truth-and-sensor
//! model and of the full pipeline (truth, sensors, KF, EKF, 27-state MEKF, SMO), on the
//! reference (one thread, all threads) and on the GPU adapter (f32, f64), side by side in one
//! run. Writes `benchmarks/results/throughput.csv`.
//!
//! Usage: `cargo run --profile ci -p attmc-benchmarks -- [--runs N] [--steps K] [--gpu-instances M] [--gpu-steps S]`
//! (a `--release` build currently stalls in the lavapipe leg: benchmarks/README.md).

use attmc::gpu::GpuContext;
use attmc::gpu_pipeline::run_pipeline;
use attmc::scenario::Scenario;
use attmc_reference::InstanceParams;
use attmc_reference::bank::Bank;
use attmc_reference::estimator::StepInputs;
use attmc_reference::truth::{self, RunStreams};
use rayon::prelude::*;
use std::io::Write;
use std::time::Instant;

fn arg(args: &[String], name: &str, default: f64) -> f64 {
    args.windows(2).find(|w| w[0] == name).and_then(|w| w[1].parse().ok()).unwrap_or(default)
}

/// Advance one run; the checksum keeps the work from being optimised away.
fn one_run(r: usize, p: &InstanceParams, steps: u32, estimators: bool) -> f64 {
    let rng = RunStreams::new(1, r as u32);
    let mut s = truth::initial_state(p);
    let mut bank = Bank::new(p);
    for _ in 0..steps {
        let u = truth::control_torque(p, &s, None);
        let m = truth::step(p, &mut s, &u, &rng);
        if estimators {
            let inputs =
                StepInputs { t_s: truth::time_of(p, s.step), control_nm: u, gyro: m.gyro, heads: m.heads };
            bank.step(p, &inputs);
        }
    }
    s.q_bi.0[0] + bank.mekf.q.0[0]
}

fn reference(params: &[InstanceParams], steps: u32, parallel: bool, estimators: bool) -> f64 {
    if parallel {
        params.par_iter().enumerate().map(|(r, p)| one_run(r, p, steps, estimators)).sum()
    } else {
        params.iter().enumerate().map(|(r, p)| one_run(r, p, steps, estimators)).sum()
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let runs = arg(&args, "--runs", 32.0) as u32;
    let steps = arg(&args, "--steps", 600.0) as u32;
    let gpu_instances = arg(&args, "--gpu-instances", 64.0) as u32;
    let scenario = Scenario::load("thesis-case1")?;
    let params: Vec<_> =
        (0..runs).map(|r| scenario.instance(1, r).map(|(p, _)| p)).collect::<Result<_, _>>()?;
    let threads = rayon::current_num_threads();
    std::fs::create_dir_all("benchmarks/results")?;
    let mut csv = std::fs::File::create("benchmarks/results/throughput.csv")?;
    writeln!(csv, "workload,backend,precision,threads,instances,steps,seconds,instance_steps_per_s")?;
    println!("thesis-case1, reference: {runs} instances × {steps} steps; GPU: {gpu_instances} instances");
    let mut line = |w: &str,
                    b: &str,
                    prec: &str,
                    th: usize,
                    n: u32,
                    k: u32,
                    secs: f64|
     -> anyhow::Result<f64> {
        let rate = f64::from(n) * f64::from(k) / secs;
        println!(
            "{w:<9} {b:<26} {prec:<4} {th:>2} thr {n:>6} × {k:>5}  {secs:8.3} s  {rate:12.4e} instance-steps/s"
        );
        writeln!(csv, "{w},{b},{prec},{th},{n},{k},{secs},{rate}")?;
        Ok(rate)
    };
    for (w, est) in [("truth", false), ("pipeline", true)] {
        for (b, par, th) in [("reference-1-thread", false, 1), ("reference-all-threads", true, threads)] {
            let t0 = Instant::now();
            let chk = reference(&params, steps, par, est);
            let secs = t0.elapsed().as_secs_f64();
            std::hint::black_box(chk);
            line(w, b, "f64", th, runs, steps, secs)?;
        }
    }
    match GpuContext::new() {
        Err(e) => println!("GPU: not measured ({e})"),
        Ok(gpu) => {
            let name = format!("gpu:{}", gpu.report.name.replace(',', " "));
            let gparams: Vec<_> = (0..gpu_instances)
                .map(|r| scenario.instance(1, r).map(|(p, _)| p))
                .collect::<Result<_, _>>()?;
            let gsteps = arg(&args, "--gpu-steps", 16.0) as u32;
            let precisions = args
                .iter()
                .position(|a| a == "--precision")
                .and_then(|i| args.get(i + 1))
                .map_or("f32,f64", |s| s.as_str());
            for prec in precisions.split(',') {
                if prec == "f64" && !gpu.report.shader_f64 {
                    continue;
                }
                // Warm up (compiles the pipeline), then time.
                let run = |k: u32| match prec {
                    "f32" => run_pipeline::<f32>(
                        &gpu,
                        &gparams,
                        1,
                        0,
                        attmc::gpu_truth::Dispatch::new(k, 1024),
                        false,
                    )
                    .map(|_| ()),
                    _ => run_pipeline::<f64>(
                        &gpu,
                        &gparams,
                        1,
                        0,
                        attmc::gpu_truth::Dispatch::new(k, 1024),
                        false,
                    )
                    .map(|_| ()),
                };
                let t0 = Instant::now();
                run(8)?;
                eprintln!("{prec} warm-up (pipeline compile + 8 steps): {:.1} s", t0.elapsed().as_secs_f64());
                let t0 = Instant::now();
                run(gsteps)?;
                let secs = t0.elapsed().as_secs_f64();
                line("pipeline", &name, prec, 0, gpu_instances, gsteps, secs)?;
            }
        }
    }
    Ok(())
}
