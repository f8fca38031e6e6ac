//! The reference estimators: convergence, consistency, failure flagging, invariance (SPEC §4–§5).

use attmc::scenario::Scenario;
use attmc_reference::bank::NAMES;
use attmc_reference::params::InstanceParams;
use attmc_reference::run::{self, RunSettings};

fn settings(s: &Scenario) -> RunSettings {
    let t = s.timing();
    RunSettings {
        steps: t.steps,
        log_period_steps: t.log_period_steps,
        steady_fraction: 0.2,
        convergence_rad: 0.01f64.to_radians(),
        divergence_rad: 10f64.to_radians(),
    }
}

fn case(preset: &str, duration: f64) -> (Scenario, InstanceParams) {
    let mut s = Scenario::load(preset).unwrap();
    s.duration_s = duration;
    let p = s.instance(1, 0).unwrap().0;
    (s, p)
}

#[test]
fn explore() {
    for preset in ["thesis-case1", "thesis-case2", "thesis-case3"] {
        let (s, p) = case(preset, 3600.0);
        let t0 = std::time::Instant::now();
        let out = run::simulate(&p, 1, 0, &settings(&s));
        eprintln!("{preset}: {:.2} s", t0.elapsed().as_secs_f64());
        for (i, sm) in out.summary.iter().enumerate() {
            eprintln!("  {:5} rms {:10.3}\" max {:10.3}\" conv {:8.1} s div {} thesis-mis {:?}", NAMES[i], sm.att_rms_arcsec, sm.att_max_arcsec, sm.convergence_s, sm.diverged, sm.thesis_mis_err_arcsec);
        }
        eprintln!("  mekf mis err {:?}", out.mekf_mis_err_arcsec);
        let last = out.metrics.last().unwrap();
        for (k, v) in last.iter().enumerate() {
            let (e, m) = run::metric_name(k);
            eprint!("{e}.{m}={v:.3e} ");
        }
        eprintln!();
    }
}

#[test]
fn explore_mekf_blocks() {
    use attmc_reference::bank::Bank;
    use attmc_reference::estimator::StepInputs;
    use attmc_reference::truth::{self, RunStreams};
    for preset in ["thesis-case1", "thesis-case2"] {
        let (s, p) = case(preset, 3600.0);
        let rng = RunStreams::new(1, 0);
        let mut st = truth::initial_state(&p);
        let mut b = Bank::new(&p);
        for k in 0..s.timing().steps {
            let u = truth::control_torque(&p, &st, None);
            let m = truth::step(&p, &mut st, &u, &rng);
            let inputs = StepInputs { t_s: truth::time_of(&p, st.step), control_nm: u, gyro: m.gyro, heads: m.heads };
            b.step(&p, &inputs);
            if [10, 100, 600, 3000, 35999].contains(&k) {
                let km = &b.mekf;
                let dth = st.q_bi.mul(&km.q.conj()).to_rotvec();
                let db = st.gyro_bias - km.bias;
                let dk = p.gyro.scale_factor - km.scale;
                let d1 = run::true_misalignment(&p, 0) - km.mis[0];
                let d2 = run::true_misalignment(&p, 1) - km.mis[1];
                let e: Vec<f64> = [dth, db, dk, d1, d2].iter().flat_map(|v| v.iter().copied().collect::<Vec<_>>()).collect();
                let z: Vec<String> = (0..15).map(|i| format!("{:+.1}", e[i] / km.p[(i, i)].sqrt())).collect();
                eprintln!("{preset} k={k}: z = {}", z.join(" "));
            }
        }
    }
}

#[test]
fn explore_nees() {
    for rw in ["0.0", "1.0"] {
        let text = attmc::scenario::preset("thesis-case2").unwrap().toml.replace(
            "misalignment_random_walk_arcsec_per_sqrt_h = 1.0",
            &format!("misalignment_random_walk_arcsec_per_sqrt_h = {rw}"),
        );
        let mut s = Scenario::from_toml_str(&text, "x").unwrap();
        s.duration_s = 3600.0;
        let set = settings(&s);
        let runs = 12;
        let outs: Vec<_> = (0..runs).map(|r| run::simulate(&s.instance(1, r).unwrap().0, 1, r, &set)).collect();
        let mut line = format!("rw {rw}:");
        for t in [10usize, 100, 600, 1200, 2400, 3599] {
            let full: f64 = outs.iter().map(|o| o.metrics[t][run::metric_index(2, 2)]).sum::<f64>() / f64::from(runs);
            let att: f64 = outs.iter().map(|o| o.metrics[t][16]).sum::<f64>() / f64::from(runs);
            line += &format!(" t{t}: {full:.1}/{att:.2}");
        }
        let mis: f64 = outs.iter().map(|o| o.mekf_mis_err_arcsec[0].iter().map(|v| v * v).sum::<f64>() / 3.0).sum::<f64>() / f64::from(runs);
        let att: f64 = outs.iter().map(|o| o.summary[2].att_rms_arcsec.powi(2)).sum::<f64>() / f64::from(runs);
        eprintln!("{line}  mis1 rms/axis {:.2}\" att rms {:.2}\"", mis.sqrt(), att.sqrt());
    }
}
