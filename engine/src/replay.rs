//! The per-step trace `attmc replay` writes: truth, sensor outputs and every estimator's
//! estimate and error at every truth step of one run, from the reference.

use attmc_reference::bank::NAMES;
use attmc_reference::constants::{ARCSEC_PER_RAD, DEG_PER_RAD};
use attmc_reference::params::InstanceParams;
use attmc_reference::run::{StepView, estimates_bi};

/// Column names.
pub fn header() -> Vec<String> {
    let mut h: Vec<String> = vec!["t_s".into()];
    h.extend((0..4).map(|i| format!("q_bi_{i}")));
    h.extend(["x", "y", "z"].map(|a| format!("w_bi_{a}_rad_s")));
    h.extend(["x", "y", "z"].map(|a| format!("gyro_bias_{a}_rad_s")));
    h.extend(["x", "y", "z"].map(|a| format!("control_{a}_n_m")));
    h.extend(["x", "y", "z"].map(|a| format!("gyro_{a}_rad_s")));
    for k in 0..attmc_reference::constants::MAX_HEADS {
        h.push(format!("str{}_measured", k + 1));
    }
    for e in NAMES {
        h.push(format!("{e}_att_err_arcsec"));
        h.push(format!("{e}_rate_err_deg_h"));
        h.extend((0..4).map(|i| format!("{e}_q_bi_{i}")));
    }
    h
}

/// One step's row (empty fields where a sensor produced nothing or an estimator has no
/// estimate yet).
pub fn row(p: &InstanceParams, v: &StepView) -> Vec<String> {
    let f = |x: f64| format!("{x:e}");
    let s = v.truth;
    let mut r = vec![format!("{}", v.t_s)];
    r.extend(s.q_bi.canonical().0.iter().map(|x| f(*x)));
    r.extend(s.w_bi.iter().map(|x| f(*x)));
    r.extend(s.gyro_bias.iter().map(|x| f(*x)));
    r.extend(v.control_nm.iter().map(|x| f(*x)));
    match v.meas.gyro {
        Some(g) => r.extend(g.iter().map(|x| f(*x))),
        None => r.extend(std::iter::repeat_n(String::new(), 3)),
    }
    r.extend(v.meas.heads.iter().map(|h| u8::from(h.is_some()).to_string()));
    let b = v.bank;
    let q_hat =
        estimates_bi(p, v.t_s, &b.kf.q(), &b.ekf.q(), &b.smo.q, b.mekf.initialised.then_some(b.mekf.q));
    let rates = [Some(b.kf.w()), Some(b.ekf.w()), b.mekf.initialised.then_some(b.mekf.w), Some(b.smo.w)];
    for (q, w) in q_hat.iter().zip(rates) {
        match (q, w) {
            (Some(q), Some(w)) => {
                r.push(f(q.angle_to(&s.q_bi) * ARCSEC_PER_RAD));
                r.push(f((w - s.w_bi).norm() * DEG_PER_RAD * 3600.0));
                r.extend(q.canonical().0.iter().map(|x| f(*x)));
            }
            _ => r.extend(std::iter::repeat_n(String::new(), 6)),
        }
    }
    r
}
