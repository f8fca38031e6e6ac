//! Scenario schema tests: presets, round trips, every validation rule, and no panics.

use super::*;
use proptest::prelude::*;

fn case1() -> &'static str {
    preset("thesis-case1").unwrap().toml
}

/// Load case 1 with one line replaced (the line must exist).
fn with_line(old: &str, new: &str) -> Result<Scenario, ScenarioError> {
    let text = case1();
    assert!(text.contains(old), "test bug: `{old}` not in the preset");
    Scenario::from_toml_str(&text.replacen(old, new, 1), "test")
}

fn expect_field(res: Result<Scenario, ScenarioError>, field: &str) -> String {
    let err = res.expect_err("should be rejected");
    assert!(err.names(field), "expected an error naming `{field}`, got: {err}");
    err.to_string()
}

#[test]
fn presets_load_and_round_trip() {
    for p in PRESETS {
        let s = Scenario::from_toml_str(p.toml, p.name).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.name, p.name);
        let again = Scenario::from_toml_str(&s.to_toml(), "round trip").unwrap();
        assert_eq!(s, again, "{} does not round-trip through to_toml", p.name);
        assert_eq!(s.timing().steps, 36_000);
    }
}

#[test]
fn presets_differ_as_the_thesis_says() {
    let c1 = Scenario::load("thesis-case1").unwrap();
    let c2 = Scenario::load("thesis-case2").unwrap();
    let c3 = Scenario::load("thesis-case3").unwrap();
    assert_eq!(c1.initial.rate_body_lvlh_rad_s[0].nominal(), 0.02);
    assert_eq!(c2.initial.rate_body_lvlh_rad_s[0].nominal(), 0.2);
    let sigma = |s: &Scenario| match s.star_tracker.heads[0].misalignment_arcsec[0] {
        Param::Normal { std, .. } => std,
        _ => panic!("misalignment should be a normal"),
    };
    assert_eq!(sigma(&c2), 30.0);
    assert!((sigma(&c3) / sigma(&c2) - 50f64.sqrt()).abs() < 1e-12);
}

#[test]
fn sampling_depends_only_on_seed_run_and_path() {
    let s = Scenario::load("thesis-case1").unwrap();
    let (a, da) = s.instance(7, 3).unwrap();
    let (b, db) = s.instance(7, 3).unwrap();
    assert_eq!(a, b);
    assert_eq!(da, db);
    let (c, _) = s.instance(7, 4).unwrap();
    assert_ne!(a.gyro.bias0_rad_s, c.gyro.bias0_rad_s);
    // Dispersing one more parameter leaves every other draw unchanged.
    let t = case1().replacen(
        "density_kg_m3 = 3.96e-12",
        "density_kg_m3 = { dist = \"uniform\", min = 1e-12, max = 5e-12 }",
        1,
    );
    let s2 = Scenario::from_toml_str(&t, "t").unwrap();
    let (_, d2) = s2.instance(7, 3).unwrap();
    for (path, v) in &da {
        let w = d2.iter().find(|(p, _)| p == path).unwrap().1;
        assert_eq!(*v, w, "{path}");
    }
    assert_eq!(d2.len(), da.len() + 1);
    assert_eq!(s.dispersed_paths(), da.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>());
}

#[test]
fn sampled_values_have_the_declared_distribution() {
    let s = Scenario::load("thesis-case1").unwrap();
    let n = 4000;
    let (mut m, mut m2) = (0.0, 0.0);
    for run in 0..n {
        let (_, d) = s.instance(11, run).unwrap();
        let v = d.iter().find(|(p, _)| p == "star_tracker.heads[0].misalignment_arcsec[1]").unwrap().1;
        m += v;
        m2 += v * v;
    }
    let mean = m / f64::from(n);
    let std = (m2 / f64::from(n) - mean * mean).sqrt();
    // σ 30": standard error of the mean 0.47", of the std 0.34".
    assert!(mean.abs() < 2.0, "{mean}");
    assert!((std - 30.0).abs() < 1.5, "{std}");
}

#[test]
fn unknown_keys_are_named() {
    let msg =
        expect_field(with_line("rate_hz = 10.0\narw", "rate_hz = 10.0\nrate_hzz = 3\narw"), "gyro.rate_hzz");
    assert!(msg.contains("rate_hzz"), "{msg}");
    let err = with_line("[orbit]\n", "bogus = 1\n[orbit]\n").unwrap_err();
    assert!(err.to_string().contains("bogus"), "{err}");
}

#[test]
fn missing_and_mistyped_fields_are_named() {
    expect_field(with_line("dt_s = 0.1\n", ""), "");
    let e = with_line("dt_s = 0.1", "dt_s = \"fast\"").unwrap_err();
    assert!(e.names("dt_s"), "{e}");
    let e = with_line("area_m2 = 10.0", "area_m2 = { dist = \"gamma\", k = 2.0 }").unwrap_err();
    assert!(e.names("torques.drag.area_m2") && e.to_string().contains("gamma"), "{e}");
}

#[test]
fn bad_quaternions_are_rejected() {
    expect_field(
        with_line("q_body_lvlh = [0.2, 0.3, 0.6, 0.8]", "q_body_lvlh = [0.0, 0.0, 0.0, 0.0]"),
        "initial.q_body_lvlh",
    );
    expect_field(
        with_line("q_body_lvlh = [0.2, 0.3, 0.6, 0.8]", "q_body_lvlh = [nan, 0.3, 0.6, 0.8]"),
        "initial.q_body_lvlh",
    );
    expect_field(
        with_line("q_desired_lvlh = [1.0, 0.0, 0.0, 0.0]", "q_desired_lvlh = [0.0, 0.0, 0.0, 0.0]"),
        "control.q_desired_lvlh",
    );
    expect_field(
        with_line(
            "mount_q_sensor_body = [0.2501, -0.25, 0.067, 0.933]",
            "mount_q_sensor_body = [inf, 0.0, 0.0, 0.0]",
        ),
        "star_tracker.heads[0].mount_q_sensor_body",
    );
    expect_field(
        with_line("q_lvlh_eci_initial = [1.0, 0.0, 0.0, 0.0]", "q_lvlh_eci_initial = [0.0, 0.0, 0.0, 0.0]"),
        "orbit.q_lvlh_eci_initial",
    );
}

#[test]
fn bad_inertia_is_rejected() {
    let j = "inertia_kg_m2 = [[3000.0, 0.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0]]";
    let m = expect_field(
        with_line(j, "inertia_kg_m2 = [[3000.0, 5.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0]]"),
        "spacecraft.inertia_kg_m2",
    );
    assert!(m.contains("symmetric"), "{m}");
    let m = expect_field(
        with_line(j, "inertia_kg_m2 = [[-3000.0, 0.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0]]"),
        "spacecraft.inertia_kg_m2",
    );
    assert!(m.contains("positive definite"), "{m}");
    let m = expect_field(
        with_line(j, "inertia_kg_m2 = [[500.0, 0.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0]]"),
        "spacecraft.inertia_kg_m2",
    );
    assert!(m.contains("triangle"), "{m}");
}

#[test]
fn bad_time_steps_are_rejected() {
    expect_field(with_line("dt_s = 0.1", "dt_s = 0.0"), "dt_s");
    expect_field(with_line("dt_s = 0.1", "dt_s = -0.1"), "dt_s");
    expect_field(with_line("dt_s = 0.1", "dt_s = nan"), "dt_s");
    expect_field(with_line("dt_s = 0.1", "dt_s = inf"), "dt_s");
    let m = expect_field(with_line("duration_s = 3600.0", "duration_s = 0.05"), "duration_s");
    assert!(m.contains("shorter than dt"), "{m}");
    expect_field(with_line("duration_s = 3600.0", "duration_s = 3600.05"), "duration_s");
    expect_field(with_line("log_interval_s = 1.0", "log_interval_s = 0.25"), "log_interval_s");
}

#[test]
fn sensor_rates_must_divide_the_step_rate() {
    let m = expect_field(with_line("rate_hz = 10.0\narw", "rate_hz = 3.0\narw"), "gyro.rate_hz");
    assert!(m.contains("whole number of steps"), "{m}");
    expect_field(
        with_line("rate_hz = 10.0\n# The thesis", "rate_hz = 20.0\n# The thesis"),
        "star_tracker.rate_hz",
    );
    expect_field(with_line("rate_hz = 10.0\narw", "rate_hz = 0.0\narw"), "gyro.rate_hz");
    // 5 Hz at 10 Hz steps is two steps per sample: fine.
    let s = with_line("rate_hz = 10.0\narw", "rate_hz = 5.0\narw").unwrap();
    assert_eq!(s.timing().gyro_period_steps, 2);
}

#[test]
fn negative_noise_is_rejected() {
    expect_field(
        with_line("arw_rad_per_sqrt_s = 3.1622776601683795e-7", "arw_rad_per_sqrt_s = -1e-7"),
        "gyro.arw_rad_per_sqrt_s",
    );
    expect_field(
        with_line("rrw_rad_per_s_3_2 = 3.1622776601683795e-10", "rrw_rad_per_s_3_2 = -1e-10"),
        "gyro.rrw_rad_per_s_3_2",
    );
    expect_field(
        with_line(
            "noise_x_arcsec_3sigma = [7.5, 10.8, 17.3, 45.0]",
            "noise_x_arcsec_3sigma = [7.5, -10.8, 17.3, 45.0]",
        ),
        "star_tracker.noise_x_arcsec_3sigma",
    );
    expect_field(
        with_line(
            "{ dist = \"normal\", mean = 0.0, std = 0.1 },",
            "{ dist = \"normal\", mean = 0.0, std = -0.1 },",
        ),
        "gyro.initial_bias_deg_h[0]",
    );
    expect_field(
        with_line("noise_rates_deg_s = [0.1, 0.5, 1.0, 4.0]", "noise_rates_deg_s = [0.1, 1.5, 1.0, 4.0]"),
        "star_tracker.noise_rates_deg_s",
    );
}

#[test]
fn bad_dispersions_and_physics_are_rejected() {
    expect_field(with_line("area_m2 = 10.0", "area_m2 = -10.0"), "torques.drag.area_m2");
    expect_field(
        with_line("area_m2 = 10.0", "area_m2 = { dist = \"uniform\", min = 12.0, max = 8.0 }"),
        "torques.drag.area_m2",
    );
    expect_field(
        with_line("area_m2 = 10.0", "area_m2 = { dist = \"normal\", mean = 10.0, std = 5.0 }"),
        "torques.drag.area_m2",
    );
    expect_field(
        with_line("sun_direction_eci = [1.0, 0.0, 0.0]", "sun_direction_eci = [0.0, 0.0, 0.0]"),
        "torques.solar_pressure.sun_direction_eci",
    );
    expect_field(with_line("altitude_km = 400.0", "altitude_km = -5.0"), "orbit.altitude_km");
}

#[test]
fn head_count_is_checked() {
    let text = case1();
    let first = text.find("[[star_tracker.heads]]").unwrap();
    let e = Scenario::from_toml_str(&text[..first], "t").unwrap_err();
    assert!(e.to_string().contains("heads"), "{e}");
}

#[test]
fn several_problems_are_reported_together() {
    let t = case1().replacen("dt_s = 0.1", "dt_s = -1.0", 1).replacen(
        "altitude_km = 400.0",
        "altitude_km = 0.0",
        1,
    );
    let e = Scenario::from_toml_str(&t, "t").unwrap_err();
    assert!(e.names("dt_s") && e.names("orbit.altitude_km"), "{e}");
}

#[test]
fn attitude_dispersions_parse_and_sample_unit_quaternions() {
    let s = with_line("q_body_lvlh = [0.2, 0.3, 0.6, 0.8]", "q_body_lvlh = { dist = \"uniform_attitude\" }")
        .unwrap();
    let (p, d) = s.instance(1, 2).unwrap();
    assert!((p.initial.q_bl.norm() - 1.0).abs() < 1e-15);
    assert!(d.iter().any(|(k, _)| k == "initial.q_body_lvlh[0]"));
    let s = with_line(
        "q_body_lvlh = [0.2, 0.3, 0.6, 0.8]",
        "q_body_lvlh = { dist = \"perturbed\", mean = [1.0, 0.0, 0.0, 0.0], std_deg = [1.0, 1.0, 1.0] }",
    )
    .unwrap();
    let (p, _) = s.instance(1, 2).unwrap();
    assert!(p.initial.q_bl.angle_to(&attmc_reference::Quat::IDENTITY) < 6f64.to_radians());
    assert_eq!(Scenario::from_toml_str(&s.to_toml(), "rt").unwrap(), s);
    expect_field(
        with_line("q_body_lvlh = [0.2, 0.3, 0.6, 0.8]", "q_body_lvlh = { dist = \"perturbed\" }"),
        "initial.q_body_lvlh",
    );
}

#[test]
fn unknown_preset_or_missing_file_is_an_error() {
    let e = Scenario::load("no-such-preset").unwrap_err();
    assert!(e.to_string().contains("thesis-case1"), "lists the presets: {e}");
}

/// Mutations of the preset text that exercise the parser and the validator.
fn mutate(text: &str, pos: usize, kind: u8, payload: &str) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    let pos = pos % (chars.len() + 1);
    match kind % 4 {
        0 => chars.splice(pos..pos, payload.chars()).for_each(drop),
        1 => {
            let end = (pos + payload.len().max(1)).min(chars.len());
            chars.drain(pos..end).for_each(drop);
        }
        2 => {
            let end = (pos + payload.chars().count()).min(chars.len());
            chars.splice(pos..end, payload.chars()).for_each(drop);
        }
        _ => chars.truncate(pos),
    }
    chars.into_iter().collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_presets_never_panic(pos in 0usize..6000, kind in 0u8..4,
                                   payload in prop::sample::select(vec!["0", "-", "nan", "inf", "1e400", "\"", "[", "]", "{", "}", "=", "\n", "0.0, 0.0", "[[star_tracker.heads]]", "dist = \"normal\"", "-1.0e-3", "x = 1"])) {
        for p in PRESETS {
            let t = mutate(p.toml, pos, kind, payload);
            if let Ok(s) = Scenario::from_toml_str(&t, "mutated") {
                // Whatever validates must also sample and serialise.
                let _ = s.instance(1, 0);
                let _ = s.to_toml();
            }
        }
    }

    #[test]
    fn arbitrary_strings_never_panic(text in "\\PC{0,400}") {
        let _ = Scenario::from_toml_str(&text, "arbitrary");
    }

    #[test]
    fn arbitrary_numbers_in_any_field_never_panic(pos in 0usize..6000, v in prop::num::f64::ANY) {
        let t = case1();
        let mut pos = pos % t.len();
        while !t.is_char_boundary(pos) {
            pos -= 1;
        }
        // Replace the number that starts at or after `pos`.
        let start = t[pos..].find(|c: char| c.is_ascii_digit()).map(|i| i + pos);
        if let Some(start) = start {
            let end = t[start..].find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-')).map_or(t.len(), |i| i + start);
            let lit = if v.is_nan() { "nan".to_string() } else if v.is_infinite() { if v > 0.0 { "inf".into() } else { "-inf".into() } } else { format!("{v:?}") };
            let text = format!("{}{}{}", &t[..start], lit, &t[end..]);
            if let Ok(s) = Scenario::from_toml_str(&text, "numbers") {
                let _ = s.instance(3, 1);
            }
        }
    }
}

/// Every field path the schema accepts, `[]` for an element of an array of tables: the leaves
/// of every preset with its optional fields filled in.
fn schema_paths() -> std::collections::BTreeSet<String> {
    let mut out = std::collections::BTreeSet::new();
    for p in PRESETS {
        let mut s = Scenario::load(p.name).unwrap();
        s.control.kp_n_m.get_or_insert([1.0; 3]);
        s.control.kd_n_m_s.get_or_insert([1.0; 3]);
        s.control.saturation_n_m.get_or_insert([1.0; 3]);
        s.star_tracker.max_rate_deg_s.get_or_insert(1.0);
        let tree: toml::Value = toml::from_str(&s.to_toml()).unwrap();
        let mut leaves = Vec::new();
        super::path::leaf_paths(&tree, "", &mut leaves);
        for (path, _) in leaves {
            let mut norm = String::new();
            let mut in_index = false;
            for c in path.chars() {
                match c {
                    '[' => {
                        in_index = true;
                        norm.push('[');
                    }
                    ']' => {
                        in_index = false;
                        norm.push(']');
                    }
                    _ if in_index => {}
                    _ => norm.push(c),
                }
            }
            out.insert(norm);
        }
    }
    out
}

/// docs/scenarios.md documents every field the schema accepts (as `` `path` ``), and every
/// field its tables document is one the schema accepts.
#[test]
fn docs_scenarios_md_names_every_field_and_no_other() {
    let doc = include_str!("../../../docs/scenarios.md");
    let fields = schema_paths();
    assert!(fields.len() > 50, "only {} fields: is the walk over the presets broken?", fields.len());
    let missing: Vec<&String> = fields.iter().filter(|f| !doc.contains(&format!("`{f}`"))).collect();
    assert!(missing.is_empty(), "docs/scenarios.md does not document {missing:?}");
    let is_path = |t: &str| {
        t.starts_with(|c: char| c.is_ascii_lowercase())
            && t.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || "_.[]".contains(c))
    };
    for line in doc.lines() {
        let Some(rest) = line.strip_prefix("| `") else { continue };
        let Some(end) = rest.find('`') else { continue };
        let first = &rest[..end];
        if is_path(first) {
            let table = first == "star_tracker.heads";
            assert!(
                table || fields.contains(first),
                "docs/scenarios.md documents `{first}`, which the schema does not accept"
            );
        }
    }
}

/// Values that would give empty or non-finite outputs are rejected, naming the field.
#[test]
fn out_of_range_values_that_would_spoil_the_outputs_are_rejected() {
    let e = expect_field(with_line("log_interval_s = 1.0", "log_interval_s = 7200.0"), "log_interval_s");
    assert!(e.contains("no sample would be logged"), "{e}");
    let e = expect_field(
        with_line(
            "noise_y_arcsec_3sigma = [8.4, 11.6, 18.6, 45.0]",
            "noise_y_arcsec_3sigma = [8.4, 11.6, 1e30, 45.0]",
        ),
        "star_tracker.noise_y_arcsec_3sigma",
    );
    assert!(e.contains("half a turn"), "{e}");
    expect_field(
        with_line(
            "low_frequency_arcsec_3sigma = [4.5, 2.5, 2.5]",
            "low_frequency_arcsec_3sigma = [4.5, -2.5, 2.5]",
        ),
        "star_tracker.heads[0].low_frequency_arcsec_3sigma[1]",
    );
    expect_field(with_line("reflectance = 0.6", "reflectance = 807.0"), "torques.solar_pressure.reflectance");
    expect_field(
        with_line("reflectance = 0.6", "reflectance = { dist = \"normal\", mean = 0.9, std = 0.1 }"),
        "torques.solar_pressure.reflectance",
    );
    // The edges stay valid.
    with_line("reflectance = 0.6", "reflectance = 1.0").unwrap();
    with_line("log_interval_s = 1.0", "log_interval_s = 3600.0").unwrap();
}

/// A fixed-length array (`[f64; N]`, `[Param; N]`) with extra elements is an error naming the
/// array and both counts: serde's array impl reads N elements and would drop the rest unread.
#[test]
fn extra_array_elements_are_rejected() {
    let m = expect_field(
        with_line(
            "noise_rates_deg_s = [0.1, 0.5, 1.0, 4.0]",
            "noise_rates_deg_s = [0.1, 0.5, 1.0, 4.0, \"x\", nan, [1]]",
        ),
        "star_tracker.noise_rates_deg_s",
    );
    assert!(m.contains("7 elements, expected 4"), "{m}");
    let j = "inertia_kg_m2 = [[3000.0, 0.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0]]";
    let e = with_line(
        j,
        "inertia_kg_m2 = [[3000.0, 0.0, 0.0, 1.0], [0.0, 21000.0, 0.0, 1.0], [0.0, 0.0, 20000.0, 1.0]]",
    )
    .unwrap_err();
    for row in 0..3 {
        assert!(e.names(&format!("spacecraft.inertia_kg_m2[{row}]")), "{e}");
    }
    assert!(e.to_string().contains("4 elements, expected 3"), "{e}");
    let m = expect_field(
        with_line(
            j,
            "inertia_kg_m2 = [[3000.0, 0.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0], [1.0, 1.0, 1.0]]",
        ),
        "spacecraft.inertia_kg_m2",
    );
    assert!(m.contains("4 elements, expected 3"), "{m}");
    // Inside an array of tables, and an extra dispersion table.
    let m = expect_field(
        with_line(
            "mount_q_sensor_body = [0.2501, -0.25, 0.067, 0.933]",
            "mount_q_sensor_body = [0.2501, -0.25, 0.067, 0.933, 0.0]",
        ),
        "star_tracker.heads[0].mount_q_sensor_body",
    );
    assert!(m.contains("5 elements, expected 4"), "{m}");
    expect_field(
        with_line(
            "    { dist = \"normal\", mean = 0.0, std = 0.1 },\n]",
            "    { dist = \"normal\", mean = 0.0, std = 0.1 },\n    { dist = \"gamma\" },\n]",
        ),
        "gyro.initial_bias_deg_h",
    );
    // Too short stays an error, and so does a wrong type among the N read.
    expect_field(
        with_line("noise_rates_deg_s = [0.1, 0.5, 1.0, 4.0]", "noise_rates_deg_s = [0.1, 0.5, 1.0]"),
        "star_tracker.noise_rates_deg_s",
    );
}

/// Every fixed-length array of the schema (the optional ones and the perturbed attitude's
/// `mean` and `std_deg` included) rejects one more element, naming the array; the same file
/// without it loads.
#[test]
fn every_fixed_length_array_rejects_an_extra_element() {
    fn arrays(v: &toml::Value, path: &str, out: &mut Vec<String>) {
        match v {
            toml::Value::Table(t) => {
                for (k, child) in t {
                    let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                    arrays(child, &p, out);
                }
            }
            toml::Value::Array(a) => {
                // Variable-length lists are not fixed arrays.
                if path != "estimators.run" && path != "star_tracker.heads" {
                    out.push(path.to_string());
                }
                for (i, child) in a.iter().enumerate() {
                    arrays(child, &format!("{path}[{i}]"), out);
                }
            }
            _ => {}
        }
    }
    fn node<'a>(mut v: &'a mut toml::Value, path: &str) -> &'a mut toml::Value {
        for seg in path.split('.') {
            let (key, rest) = seg.split_once('[').unwrap_or((seg, ""));
            v = &mut v[key];
            for i in rest.split('[').filter(|s| !s.is_empty()) {
                v = &mut v[i.trim_end_matches(']').parse::<usize>().unwrap()];
            }
        }
        v
    }
    let mut checked = 0;
    for perturbed in [false, true] {
        let mut s = Scenario::load("thesis-case1").unwrap();
        s.control.kp_n_m = Some([1.0; 3]);
        s.control.kd_n_m_s = Some([1.0; 3]);
        s.control.saturation_n_m = Some([1.0; 3]);
        if perturbed {
            s.initial.q_body_lvlh =
                AttitudeParam::Perturbed { mean: [1.0, 0.0, 0.0, 0.0], std_deg: [1.0; 3] };
        }
        let tree = toml::Value::try_from(&s).unwrap();
        assert_eq!(Scenario::from_toml_str(&toml::to_string(&tree).unwrap(), "filled").unwrap(), s);
        let mut paths = Vec::new();
        arrays(&tree, "", &mut paths);
        for path in paths {
            let mut t = tree.clone();
            let a = node(&mut t, &path).as_array_mut().unwrap();
            let n = a.len();
            a.push(a[0].clone());
            let e = Scenario::from_toml_str(&toml::to_string(&t).unwrap(), "longer")
                .expect_err(&format!("`{path}` with {} elements accepted", n + 1));
            // An attitude's arrays are read through an untagged enum, whose error names the field.
            let attitude = path.starts_with("initial.q_body_lvlh");
            let field = if attitude { "initial.q_body_lvlh" } else { &path };
            assert!(e.names(field), "`{path}` + 1 element: {e}");
            if !attitude {
                let want = format!("{} elements, expected {n}", n + 1);
                assert!(e.to_string().contains(&want), "`{path}`: {e}");
            }
            checked += 1;
        }
    }
    // 36 arrays in the preset with its optional ones (the inertia counts 1 + 3 rows, each head 5),
    // 37 with the perturbed attitude's `mean` and `std_deg` instead of a quaternion.
    assert!(checked >= 36 + 37, "only {checked} arrays: is the walk broken?");
}

/// What has no extra element still loads: dispersion tables (`three_sigma`, `fixed`), integers
/// for floats, omitted defaults and optional fields given.
#[test]
fn arrays_of_the_right_length_in_any_form_still_load() {
    let t = case1()
        .replacen(
            "inertia_scale = [1.0, 1.0, 1.0]",
            "inertia_scale = [1, { dist = \"fixed\", value = 1.0 }, { dist = \"normal\", mean = 1.0, three_sigma = 0.03 }]",
            1,
        )
        .replacen(
            "q_body_lvlh = [0.2, 0.3, 0.6, 0.8]",
            "q_body_lvlh = { dist = \"perturbed\", mean = [1, 0, 0, 0], std_deg = [1, 2, 3] }",
            1,
        )
        .replacen("feedback = \"truth\"", "feedback = \"truth\"\nkp_n_m = [1, 2, 3]\nsaturation_n_m = [0.1, 0.1, 0.1]", 1)
        .replacen("initial_covariance = 1e-6", "initial_covariance = 1e-6\nrun = [\"smo\", \"kf\"]", 1);
    let t: String = t.lines().filter(|l| !l.starts_with("description")).collect::<Vec<_>>().join("\n");
    let s = Scenario::from_toml_str(&t, "forms").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.control.kp_n_m, Some([1.0, 2.0, 3.0]));
    assert_eq!(s.estimators.run, vec![EstimatorName::Kf, EstimatorName::Smo]);
    assert_eq!(Scenario::from_toml_str(&s.to_toml(), "rt").unwrap(), s);
}

/// Components so large that the squared norm overflows passed "finite, not zero" and normalised
/// to zeros (`--set 'initial.q_body_lvlh=[1e200, 1e200, 1e200, 1e200]'` ran all non-finite).
#[test]
fn quaternions_too_large_to_normalise_are_rejected() {
    let huge = "[1e200, 1e200, 1e200, 1e200]";
    for (line, field) in [
        ("q_body_lvlh = [0.2, 0.3, 0.6, 0.8]", "initial.q_body_lvlh"),
        ("q_lvlh_eci_initial = [1.0, 0.0, 0.0, 0.0]", "orbit.q_lvlh_eci_initial"),
        ("initial_q_body_lvlh = [1.0, 0.0, 0.0, 0.0]", "estimators.initial_q_body_lvlh"),
        ("mount_q_sensor_body = [0.2501, -0.25, 0.067, 0.933]", "star_tracker.heads[0].mount_q_sensor_body"),
        (
            "mount_q_sensor_body = [-0.2271, -0.2708, 0.0146, 0.9353]",
            "star_tracker.heads[1].mount_q_sensor_body",
        ),
        ("q_desired_lvlh = [1.0, 0.0, 0.0, 0.0]", "control.q_desired_lvlh"),
    ] {
        let key = line.split(" = ").next().unwrap();
        let m = expect_field(with_line(line, &format!("{key} = {huge}")), field);
        assert!(m.contains("too large to normalise"), "{m}");
    }
    let m = expect_field(
        with_line(
            "q_body_lvlh = [0.2, 0.3, 0.6, 0.8]",
            &format!("q_body_lvlh = {{ dist = \"perturbed\", mean = {huge}, std_deg = [1.0, 1.0, 1.0] }}"),
        ),
        "initial.q_body_lvlh",
    );
    assert!(m.contains("too large to normalise"), "{m}");
    let m = expect_field(
        with_line("sun_direction_eci = [1.0, 0.0, 0.0]", "sun_direction_eci = [1e200, 0.0, 0.0]"),
        "torques.solar_pressure.sun_direction_eci",
    );
    assert!(m.contains("too large to normalise"), "{m}");
    // Large but normalisable stays valid.
    let s =
        with_line("q_body_lvlh = [0.2, 0.3, 0.6, 0.8]", "q_body_lvlh = [1e150, 0.0, 0.0, 1e150]").unwrap();
    let (p, _) = s.instance(1, 0).unwrap();
    assert!((p.initial.q_bl.norm() - 1.0).abs() < 1e-15);
}

/// Dispersions whose draws overflow: uniform with max − min infinite drew inf, a perturbed
/// attitude with a huge std drew NaN (tests/fuzz/scenarios/098-attitude-perturbed-std-huge).
#[test]
fn dispersions_whose_draws_overflow_are_rejected() {
    let rate = "rate_body_lvlh_rad_s = [0.02, 0.02, 0.02]";
    let m = expect_field(
        with_line(
            rate,
            "rate_body_lvlh_rad_s = [{ dist = \"uniform\", min = -1e308, max = 1e308 }, 0.02, 0.02]",
        ),
        "initial.rate_body_lvlh_rad_s[0]",
    );
    assert!(m.contains("max − min overflows") && m.contains("1e308") && m.len() < 400, "{m}");
    let m = expect_field(
        with_line(
            rate,
            "rate_body_lvlh_rad_s = [0.02, { dist = \"normal\", mean = 0.0, std = 1e308 }, 0.02]",
        ),
        "initial.rate_body_lvlh_rad_s[1]",
    );
    assert!(m.contains("6·std") && m.contains("overflows"), "{m}");
    let q = "q_body_lvlh = [0.2, 0.3, 0.6, 0.8]";
    let perturbed = |std: &str| {
        format!("q_body_lvlh = {{ dist = \"perturbed\", mean = [1.0, 0.0, 0.0, 0.0], std_deg = {std} }}")
    };
    let m = expect_field(with_line(q, &perturbed("[1e+308, 1e+308, 1e+308]")), "initial.q_body_lvlh");
    assert!(m.contains("too large"), "{m}");
    // Finite angle, but far beyond what the rotation's sine and cosine are computed for.
    expect_field(with_line(q, &perturbed("[1e20, 0.0, 0.0]")), "initial.q_body_lvlh");
    expect_field(with_line(q, &perturbed("[3820.0, 0.0, 0.0]")), "initial.q_body_lvlh");
    // The edges stay valid: wide normals and uniforms, a 3800° perturbation.
    with_line(rate, "rate_body_lvlh_rad_s = [{ dist = \"uniform\", min = -1e307, max = 1e307 }, 0.02, 0.02]")
        .unwrap();
    with_line(rate, "rate_body_lvlh_rad_s = [{ dist = \"normal\", mean = 0.0, std = 1e306 }, 0.02, 0.02]")
        .unwrap();
    let s = with_line(q, &perturbed("[3800.0, 0.0, 0.0]")).unwrap();
    for run in 0..64 {
        let (p, _) = s.instance(5, run).unwrap();
        assert!((p.initial.q_bl.norm() - 1.0).abs() < 1e-12, "run {run}: {:?}", p.initial.q_bl);
    }
    // A scenario built in code, unvalidated: the run's draw is refused, naming field and run.
    let mut s = Scenario::load("thesis-case1").unwrap();
    s.initial.rate_body_lvlh_rad_s[0] = Param::Uniform { min: -1e308, max: 1e308 };
    let e = s.instance(1, 5).unwrap_err();
    assert!(e.names("initial.rate_body_lvlh_rad_s[0]") && e.source_name.contains("run 5"), "{e}");
    s.initial.rate_body_lvlh_rad_s[0] = 0.02.into();
    s.initial.q_body_lvlh = AttitudeParam::Perturbed { mean: [1.0, 0.0, 0.0, 0.0], std_deg: [1e308; 3] };
    let e = s.instance(1, 5).unwrap_err();
    assert!(e.names("initial.q_body_lvlh") && e.source_name.contains("run 5"), "{e}");
}

/// The scaled inertia J' = D J D gets the checks `inertia_kg_m2` gets: a scale of 5e-324 made it
/// singular, 1e308 infinite, [1, 3, 1] broke the triangle inequality.
#[test]
fn scaled_inertia_must_be_a_rigid_bodys() {
    let line = "inertia_scale = [1.0, 1.0, 1.0]";
    let m = expect_field(with_line(line, "inertia_scale = [1.0, 3.0, 1.0]"), "spacecraft.inertia_scale");
    assert!(m.contains("triangle") && m.contains("63000"), "{m}");
    let m = expect_field(with_line(line, "inertia_scale = [1.0, 1.0, 5e-324]"), "spacecraft.inertia_scale");
    assert!(m.contains("no finite inverse"), "{m}");
    let m = expect_field(with_line(line, "inertia_scale = [1e308, 1.0, 1.0]"), "spacecraft.inertia_scale");
    assert!(m.contains("non-finite"), "{m}");
    // The file's own inertia too large to invert.
    let j = "inertia_kg_m2 = [[3000.0, 0.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0]]";
    let m = expect_field(
        with_line(j, "inertia_kg_m2 = [[1e308, 0.0, 0.0], [0.0, 1e308, 0.0], [0.0, 0.0, 1e308]]"),
        "spacecraft.inertia_kg_m2",
    );
    assert!(m.contains("no finite inverse"), "{m}");
    // Within the triangle inequality (axis 2 in [0.9, 1.2]) stays valid.
    with_line(line, "inertia_scale = [1.0, 1.0, 1.15]").unwrap();
    // Drawn scales: every run's draw is checked, and a bad one names the field and the run.
    let mut s = Scenario::load("thesis-case1").unwrap();
    s.spacecraft.inertia_scale[2] = normal(1.0, 0.2);
    let mut bad = 0;
    for run in 0..64 {
        match s.instance(9, run) {
            Ok((p, d)) => {
                let s2 = d.iter().find(|(k, _)| k == "spacecraft.inertia_scale[2]").unwrap().1;
                assert!((0.9..=1.2).contains(&s2), "run {run} drew {s2}");
                assert!(p.body.inertia_inv.iter().all(|v| v.is_finite()));
            }
            Err(e) => {
                assert!(
                    e.names("spacecraft.inertia_scale") && e.source_name.contains(&format!("(run {run})")),
                    "{e}"
                );
                assert!(e.to_string().contains("drew"), "{e}");
                bad += 1;
            }
        }
    }
    assert!((5..60).contains(&bad), "{bad} of 64 runs refused");
}

/// `gyro.rate_hz = 5e-324` passed (its period 1/rate is infinite), and a rate of 1e308 printed its
/// period as a 300-digit decimal.
#[test]
fn sample_periods_must_be_finite_whole_steps_and_print_short() {
    let gyro = "rate_hz = 10.0\narw";
    let st = "rate_hz = 10.0\n# The thesis";
    let m = expect_field(with_line(gyro, "rate_hz = 5e-324\narw"), "gyro.rate_hz");
    assert!(m.contains("more than 2^32 − 2"), "{m}");
    expect_field(with_line(st, "rate_hz = 5e-324\n# The thesis"), "star_tracker.rate_hz");
    // Finite but longer than a step count holds.
    expect_field(with_line(gyro, "rate_hz = 1e-300\narw"), "gyro.rate_hz");
    let m = expect_field(with_line(st, "rate_hz = 1e308\n# The thesis"), "star_tracker.rate_hz");
    assert!(m.contains("1e-308 s") && m.len() < 300, "{m}");
    let m = expect_field(with_line("altitude_km = 400.0", "altitude_km = -1e308"), "orbit.altitude_km");
    assert!(m.contains("-1e308 must be > 0") && m.len() < 200, "{m}");
    // A slow sensor is fine: 0.001 Hz is 10000 steps.
    let s = with_line(gyro, "rate_hz = 0.001\narw").unwrap();
    assert_eq!(s.timing().gyro_period_steps, 10_000);
}

#[test]
fn dispersions_name_each_dispersed_parameter_and_its_distribution() {
    let s = Scenario::from_toml_str(case1(), "case1").unwrap();
    let d = s.dispersions();
    let find = |p: &str| d.iter().find(|(q, _)| q == p).map(|(_, w)| w.as_str());
    assert_eq!(find("gyro.initial_bias_deg_h[0]"), Some("normal, mean 0, σ 0.1"));
    assert_eq!(find("star_tracker.heads[0].low_frequency_phase_rad[0]"), Some("uniform on [0, 6.283185]"));
    // One entry per dispersed parameter, a quaternion's four draws as one.
    let paths = s.dispersed_paths();
    assert!(d.len() <= paths.len() && d.iter().all(|(p, _)| paths.iter().any(|q| q.starts_with(p.as_str()))));
    assert_eq!(short(1e-9), "1e-9");
    assert_eq!(short(6.666666666666667), "6.666667");
    assert_eq!(short(250000.0), "250000");
}
