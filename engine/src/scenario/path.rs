//! Scenario parameters addressed by their dotted path (`estimators.smo.boundary_layer`,
//! `spacecraft.inertia_scale[0]`), for sweeps: the path is resolved against the scenario's TOML
//! tree, the value set there, and the result parsed and validated again, so a swept value gets
//! exactly the checks a value written in the file gets.

use super::{Scenario, ScenarioError};

/// Fields that change the step timing; a sweep runs every point in lockstep, so they cannot vary.
const TIMING_FIELDS: [&str; 5] =
    ["duration_s", "dt_s", "log_interval_s", "gyro.rate_hz", "star_tracker.rate_hz"];

/// A parameter path resolved against a scenario: the full dotted path and an optional index.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamPath {
    /// Full dotted path of the field, e.g. `estimators.smo.switching_gain`.
    pub field: String,
    /// Element of an array field (None: every element of an array, or a scalar field).
    pub index: Option<usize>,
}

impl std::fmt::Display for ParamPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.index {
            Some(i) => write!(f, "{}[{i}]", self.field),
            None => f.write_str(&self.field),
        }
    }
}

pub(super) fn leaf_paths(v: &toml::Value, prefix: &str, out: &mut Vec<(String, toml::Value)>) {
    match v {
        // A dispersion declaration (a table with `dist`) is a leaf: a parameter.
        toml::Value::Table(t) if prefix.is_empty() || !is_dist(v) => {
            for (k, child) in t {
                let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                leaf_paths(child, &p, out);
            }
        }
        // An array of tables (`[[star_tracker.heads]]`): each element by its index.
        toml::Value::Array(a) if !a.is_empty() && a.iter().all(|x| x.is_table() && !is_dist(x)) => {
            for (i, child) in a.iter().enumerate() {
                leaf_paths(child, &format!("{prefix}[{i}]"), out);
            }
        }
        _ => out.push((prefix.to_string(), v.clone())),
    }
}

fn is_dist(v: &toml::Value) -> bool {
    v.as_table().is_some_and(|t| t.contains_key("dist"))
}

/// `key` or `key[i]` of one path segment.
fn segment(seg: &str) -> (&str, Option<usize>) {
    match seg.strip_suffix(']').and_then(|t| t.split_once('[')) {
        Some((k, i)) => (k, i.parse().ok()),
        None => (seg, None),
    }
}

fn is_numeric(v: &toml::Value) -> bool {
    match v {
        toml::Value::Integer(_) | toml::Value::Float(_) => true,
        toml::Value::Table(t) => {
            t.contains_key("dist")
                && !matches!(t.get("dist"), Some(toml::Value::String(d)) if d.contains("attitude") || d == "perturbed")
        }
        toml::Value::Array(a) => !a.is_empty() && a.iter().all(|x| !x.is_array() && is_numeric(x)),
        _ => false,
    }
}

impl Scenario {
    /// Resolve a user's parameter path: a full dotted path, or a unique suffix of one
    /// (`smo.switching_gain`), optionally with `[i]`. Errors say why and list close matches.
    /// A swept parameter must be numeric and must not change the step timing.
    pub fn resolve_param(&self, text: &str) -> Result<ParamPath, String> {
        let (path, value) = self.resolve_field(text)?;
        let field = &path.field;
        if TIMING_FIELDS.contains(&field.as_str()) {
            return Err(format!(
                "`{field}` changes the step timing, which every point of a sweep shares; run separate campaigns"
            ));
        }
        if !is_numeric(&value) {
            return Err(format!("`{field}` is not a numeric parameter"));
        }
        Ok(path)
    }

    /// Resolve a field path as [`Scenario::resolve_param`] does (suffix rule, `[i]`), for any
    /// field: its path and current value.
    fn resolve_field(&self, text: &str) -> Result<(ParamPath, toml::Value), String> {
        let text = text.trim();
        let (name, index) =
            match text.strip_suffix(']').and_then(|t| t.rsplit_once('[')).filter(|(_, i)| !i.contains('.')) {
                Some((n, i)) => {
                    let i: usize =
                        i.parse().map_err(|_| format!("`{text}`: `[{i}]` is not an array index"))?;
                    (n, Some(i))
                }
                None => (text, None),
            };
        if name.is_empty() {
            return Err("the parameter path is empty".into());
        }
        let tree = toml::Value::try_from(self).expect("a scenario serialises");
        let mut leaves = Vec::new();
        leaf_paths(&tree, "", &mut leaves);
        let matches: Vec<&(String, toml::Value)> =
            leaves.iter().filter(|(p, _)| p == name || p.ends_with(&format!(".{name}"))).collect();
        let (field, value) = match matches.as_slice() {
            [one] => (one.0.clone(), &one.1),
            [] => {
                let last = name.rsplit('.').next().unwrap_or(name);
                let near: Vec<&str> =
                    leaves.iter().map(|(p, _)| p.as_str()).filter(|p| p.contains(last)).take(6).collect();
                return Err(if near.is_empty() {
                    format!("`{text}` is not a parameter of scenario `{}`", self.name)
                } else {
                    format!(
                        "`{text}` is not a parameter of scenario `{}` (did you mean {}?)",
                        self.name,
                        near.join(", ")
                    )
                });
            }
            many => {
                let all: Vec<&str> = many.iter().map(|(p, _)| p.as_str()).collect();
                return Err(format!("`{text}` is ambiguous: {}", all.join(", ")));
            }
        };
        match (value, index) {
            (toml::Value::Array(a), Some(i)) if i >= a.len() => {
                Err(format!("`{text}`: index {i} is out of range (`{field}` has {} elements)", a.len()))
            }
            (toml::Value::Array(_), _) => Ok((ParamPath { field, index }, value.clone())),
            (_, Some(_)) => Err(format!("`{text}`: `{field}` is not an array")),
            (_, None) => Ok((ParamPath { field, index: None }, value.clone())),
        }
    }

    /// The scenario with one `PATH=VALUE` override applied (`attmc run --set`): PATH as
    /// [`Scenario::resolve_param`] resolves it but for any field (timing and text fields too);
    /// VALUE a TOML value (`5`, `0.01`, `false`, `[1.0, 2.0, 3.0]`, `{ dist = "normal", mean = 0.0,
    /// std = 1.0 }`, `"mekf"`), or else taken as a string (`truth`). A scalar given to an array
    /// field without `[i]` goes to every element. The result is checked as a file would be;
    /// errors name the path and the reason.
    pub fn with_setting(&self, setting: &str) -> Result<Scenario, ScenarioError> {
        self.with_settings(&[setting.to_string()])
    }

    /// The scenario with every `PATH=VALUE` override applied in order ([`Scenario::with_setting`])
    /// and then checked once, as a file with all of them written in would be: settings that
    /// only agree together (`duration_s` and `log_interval_s` both shortened) are accepted.
    pub fn with_settings(&self, settings: &[String]) -> Result<Scenario, ScenarioError> {
        if settings.is_empty() {
            return Ok(self.clone());
        }
        let mut tree = toml::Value::try_from(self).expect("a scenario serialises");
        let mut applied = Vec::with_capacity(settings.len());
        for setting in settings {
            applied.push(self.apply_setting(&mut tree, setting)?);
        }
        let text = toml::to_string(&tree).expect("a TOML tree serialises");
        let with: Vec<String> = applied.iter().map(|a| format!("--set {a}")).collect();
        Scenario::from_toml_str(&text, &format!("{} with {}", self.name, with.join(" ")))
    }

    /// One `PATH=VALUE` written into `tree` (this scenario's TOML, perhaps edited already);
    /// returns the setting with its path resolved, for messages.
    fn apply_setting(&self, tree: &mut toml::Value, setting: &str) -> Result<String, ScenarioError> {
        let bad = |field: &str, reason: String| ScenarioError::one(&self.name, field.to_string(), reason);
        let Some((path_text, value_text)) = setting.split_once('=') else {
            return Err(bad("--set", format!("`{setting}`: expected PATH=VALUE")));
        };
        let (path, _) = self.resolve_field(path_text).map_err(|e| bad("--set", e))?;
        let value_text = value_text.trim();
        let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value_text}")) {
            Ok(mut t) => t.remove("v").expect("the key just parsed"),
            Err(_) if !value_text.is_empty() => toml::Value::String(value_text.to_string()),
            Err(_) => return Err(bad(&path.to_string(), "--set gives no value".into())),
        };
        // The TOML type of the slot decides between an integer and a float written alike.
        let fit = |slot: &toml::Value, v: &toml::Value| -> toml::Value {
            match (slot, v) {
                (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
                (toml::Value::Integer(_), toml::Value::Float(f)) if f.fract() == 0.0 && f.is_finite() => {
                    toml::Value::Integer(*f as i64)
                }
                _ => v.clone(),
            }
        };
        let mut node = tree;
        for seg in path.field.split('.') {
            let (key, index) = segment(seg);
            node = node.get_mut(key).ok_or_else(|| bad(&path.field, format!("`{key}` not found")))?;
            if let Some(i) = index {
                node = node.get_mut(i).ok_or_else(|| bad(&path.field, format!("`{seg}` not found")))?;
            }
        }
        match (node, path.index) {
            // In range of this scenario's array (resolve_field) but perhaps not of one an earlier
            // setting shortened.
            (toml::Value::Array(a), Some(i)) => {
                let n = a.len();
                let slot = a.get_mut(i).ok_or_else(|| {
                    bad(
                        &path.to_string(),
                        format!("index {i} is out of range (an earlier --set left {n} elements)"),
                    )
                })?;
                *slot = fit(slot, &value);
            }
            // A list of names (estimators.run) from a comma list: `--set estimators.run=kf,smo`.
            (toml::Value::Array(a), None) if a.first().is_some_and(toml::Value::is_str) && value.is_str() => {
                let list = value.as_str().unwrap_or_default();
                *a = list.split(',').map(|n| toml::Value::String(n.trim().to_string())).collect();
            }
            (toml::Value::Array(a), None) if !value.is_array() => {
                a.iter_mut().for_each(|x| *x = fit(x, &value))
            }
            (slot, _) => *slot = fit(slot, &value),
        }
        Ok(format!("{path}={value_text}"))
    }

    /// The scenario with `path` set to `value` (every element of an array field when no index
    /// is given; an integer field must get an integral value), validated again.
    pub fn with_param(&self, path: &ParamPath, value: f64) -> Result<Scenario, ScenarioError> {
        let err = |reason: String| ScenarioError::one(&self.name, path.to_string(), reason);
        let mut tree = toml::Value::try_from(self).expect("a scenario serialises");
        let mut node = &mut tree;
        for seg in path.field.split('.') {
            let (key, index) = segment(seg);
            node = node.get_mut(key).ok_or_else(|| err(format!("`{key}` not found")))?;
            if let Some(i) = index {
                node = node.get_mut(i).ok_or_else(|| err(format!("`{seg}` not found")))?;
            }
        }
        let set = |slot: &mut toml::Value| -> Result<(), ScenarioError> {
            *slot = match slot {
                toml::Value::Integer(_) => {
                    if value.fract() != 0.0 || !value.is_finite() {
                        return Err(err(format!("is an integer; {value} is not")));
                    }
                    toml::Value::Integer(value as i64)
                }
                _ => toml::Value::Float(value),
            };
            Ok(())
        };
        match (node, path.index) {
            (toml::Value::Array(a), Some(i)) => set(&mut a[i])?,
            (toml::Value::Array(a), None) => a.iter_mut().try_for_each(set)?,
            (slot, _) => set(slot)?,
        }
        let text = toml::to_string(&tree).expect("a TOML tree serialises");
        Scenario::from_toml_str(&text, &format!("{} with {path} = {value}", self.name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case1() -> Scenario {
        Scenario::load("thesis-case1").unwrap()
    }

    #[test]
    fn suffixes_indices_and_tables_of_arrays_resolve() {
        let s = case1();
        let p = s.resolve_param("smo.switching_gain").unwrap();
        assert_eq!(p, ParamPath { field: "estimators.smo.switching_gain".into(), index: None });
        let p = s.resolve_param("heads[1].misalignment_arcsec[2]").unwrap();
        assert_eq!(
            p,
            ParamPath { field: "star_tracker.heads[1].misalignment_arcsec".into(), index: Some(2) }
        );
        let t = s.with_param(&p, 42.0).unwrap();
        let mut tree = toml::Value::try_from(&t).unwrap();
        let v = tree["star_tracker"]["heads"][1]["misalignment_arcsec"][2].clone();
        assert_eq!(v.as_float(), Some(42.0));
        // Only that element changed.
        tree["star_tracker"]["heads"][1]["misalignment_arcsec"][2] =
            toml::Value::try_from(&s).unwrap()["star_tracker"]["heads"][1]["misalignment_arcsec"][2].clone();
        assert_eq!(tree, toml::Value::try_from(&s).unwrap());
        let all = s.with_param(&s.resolve_param("smo.switching_gain").unwrap(), 0.5).unwrap();
        assert_eq!(all.estimators.smo.switching_gain, [0.5; 7]);
    }

    #[test]
    fn bad_paths_say_why() {
        let s = case1();
        assert!(s.resolve_param("misalignment_arcsec").unwrap_err().contains("ambiguous"));
        assert!(s.resolve_param("no_such").unwrap_err().contains("not a parameter"));
        assert!(s.resolve_param("dt_s").unwrap_err().contains("timing"));
        assert!(s.resolve_param("description").unwrap_err().contains("not a numeric"));
        assert!(s.resolve_param("name").unwrap_err().contains("ambiguous"), "scenario and head names");
        assert!(s.resolve_param("smo.switching_gain[7]").unwrap_err().contains("out of range"));
        assert!(s.resolve_param("smo.boundary_layer[0]").unwrap_err().contains("not an array"));
    }

    /// `--set` edits exactly what editing the file would, and says what is wrong otherwise.
    #[test]
    fn settings_equal_the_edited_file_and_bad_ones_name_the_field() {
        let s = case1();
        let edited = |from: &str, to: &str| {
            let text = s.to_toml();
            assert!(text.contains(from), "{from}");
            Scenario::from_toml_str(&text.replacen(from, to, 1), "edited").unwrap()
        };
        let mut want = edited("rate_hz = 10.0", "rate_hz = 5.0");
        want.name = s.name.clone();
        let got = s.with_setting("gyro.rate_hz=5").unwrap();
        assert_eq!(got.gyro, want.gyro);
        assert_eq!(got.to_toml(), want.to_toml());
        let t = s.with_setting("drag.enabled=false").unwrap();
        assert!(!t.torques.drag.enabled);
        let t = s.with_setting("smo.switching_gain[2] = 0.25").unwrap();
        assert_eq!(t.estimators.smo.switching_gain[2], 0.25);
        assert_eq!(t.estimators.smo.switching_gain[0], s.estimators.smo.switching_gain[0]);
        let t = s.with_setting("smo.switching_gain=0.5").unwrap();
        assert_eq!(t.estimators.smo.switching_gain, [0.5; 7]);
        let t = s.with_setting("scenario_name_is_not_a_field=1");
        assert!(t.unwrap_err().to_string().contains("not a parameter"));
        let e = s.with_setting("gyro.rate_hz=-1").unwrap_err().to_string();
        assert!(e.contains("gyro.rate_hz"), "{e}");
        let e = s.with_setting("drag.enabled=maybe").unwrap_err().to_string();
        assert!(e.contains("torques.drag.enabled"), "{e}");
        let e = s.with_setting("gyro.rate_hz").unwrap_err().to_string();
        assert!(e.contains("PATH=VALUE"), "{e}");
    }

    /// Settings are checked together: a shorter duration with a shorter log interval is valid
    /// although the duration alone is not (its 1-s log interval would be longer).
    #[test]
    fn settings_are_checked_together_once() {
        let s = case1();
        let alone = s.with_setting("duration_s=0.5").unwrap_err().to_string();
        assert!(alone.contains("log_interval_s"), "{alone}");
        let both = ["duration_s=0.5".to_string(), "log_interval_s=0.1".to_string()];
        let t = s.with_settings(&both).unwrap();
        assert_eq!((t.duration_s, t.log_interval_s), (0.5, 0.1));
        // Still checked: a bad one among them names its field and the settings.
        let bad = ["log_interval_s=0.1".to_string(), "gyro.rate_hz=-1".to_string()];
        let e = s.with_settings(&bad).unwrap_err().to_string();
        assert!(
            e.contains("gyro.rate_hz") && e.contains("--set log_interval_s=0.1 --set gyro.rate_hz=-1"),
            "{e}"
        );
        // An index past an array an earlier setting shortened is an error, not a panic.
        let short = ["estimators.run=kf".to_string(), "estimators.run[1]=smo".to_string()];
        let e = s.with_settings(&short).unwrap_err().to_string();
        assert!(e.contains("out of range"), "{e}");
    }
}
