//! Dispersible scenario parameters: a number, or a distribution sampled per run (SPEC §6).
//!
//! In TOML a parameter is either a plain number (`scale = 1.0`) or a table naming its
//! distribution: `{ dist = "normal", mean = 0.0, std = 0.1 }` (or `three_sigma = 0.3` instead of
//! `std`), `{ dist = "uniform", min = 0.0, max = 6.283185307179586 }`. Attitudes are a
//! quaternion `[q0, q1, q2, q3]`, `{ dist = "uniform_attitude" }` (uniform on SO(3)), or
//! `{ dist = "perturbed", mean = [..], std_deg = [x, y, z] }` (a small rotation about the mean).

use super::num;
use attmc_reference::Quat;
use attmc_reference::rng::StreamCtx;
use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// A scalar parameter: fixed or drawn per run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Param {
    /// The same value in every run.
    Fixed(f64),
    /// Normal with mean and standard deviation.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (≥ 0).
        std: f64,
    },
    /// Uniform on [min, max].
    Uniform {
        /// Lower end.
        min: f64,
        /// Upper end (≥ min).
        max: f64,
    },
}

/// FNV-1a hash of a parameter's path: the `step` word of its draws in the dispersion stream,
/// so a parameter's draw depends only on (seed, run, path), not on which others are dispersed.
pub fn path_id(path: &str) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for b in path.bytes() {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    }
    h
}

impl Param {
    /// The mean (fixed value, normal mean, or uniform midpoint): what a nominal run uses.
    pub fn nominal(&self) -> f64 {
        match *self {
            Param::Fixed(v) => v,
            Param::Normal { mean, .. } => mean,
            Param::Uniform { min, max } => 0.5 * (min + max),
        }
    }

    /// Its spread: the normal's std, a uniform's (max − min)/√12, or |value| when fixed (a
    /// filter prior for a quantity it does not know).
    pub fn spread(&self) -> f64 {
        match *self {
            Param::Fixed(v) => v.abs(),
            Param::Normal { mean, std } => (std * std + mean * mean).sqrt(),
            Param::Uniform { min, max } => (max - min) / 12f64.sqrt() + 0.5 * (min + max).abs(),
        }
    }

    /// Whether the parameter varies between runs.
    pub fn is_dispersed(&self) -> bool {
        match *self {
            Param::Fixed(_) => false,
            Param::Normal { std, .. } => std != 0.0,
            Param::Uniform { min, max } => min != max,
        }
    }

    /// The value run `ctx.run` draws for the parameter at `path` (dispersion stream).
    pub fn sample(&self, ctx: &StreamCtx, path: &str) -> f64 {
        match *self {
            Param::Fixed(v) => v,
            Param::Normal { mean, std } => mean + std * ctx.normals4(path_id(path), 0)[0],
            Param::Uniform { min, max } => min + (max - min) * ctx.uniforms4(path_id(path), 0)[0],
        }
    }

    /// Problems with the declaration itself (non-finite, negative std, min > max, or so wide
    /// that a draw would overflow: a normal whose mean ± 6σ, a uniform whose max − min is not
    /// finite).
    pub fn check(&self) -> Option<String> {
        match *self {
            Param::Fixed(v) if !v.is_finite() => Some(format!("value {v} is not finite")),
            Param::Normal { mean, std } if !mean.is_finite() || !std.is_finite() => {
                Some("normal mean and std must be finite".into())
            }
            Param::Normal { std, .. } if std < 0.0 => Some(format!("normal std {} is negative", num(std))),
            // Draws are mean + std·n with |n| < 5.9 (Box–Muller from 24-bit uniforms).
            Param::Normal { mean, std }
                if !(mean - 6.0 * std).is_finite() || !(mean + 6.0 * std).is_finite() =>
            {
                Some(format!(
                    "normal mean {} ± 6·std {} overflows (draws would be infinite)",
                    num(mean),
                    num(std)
                ))
            }
            Param::Uniform { min, max } if !min.is_finite() || !max.is_finite() => {
                Some("uniform min and max must be finite".into())
            }
            Param::Uniform { min, max } if min > max => {
                Some(format!("uniform min {} exceeds max {}", num(min), num(max)))
            }
            // Draws are min + (max − min)·u.
            Param::Uniform { min, max } if !(max - min).is_finite() => Some(format!(
                "uniform max − min overflows (min {}, max {}: draws would be infinite)",
                num(min),
                num(max)
            )),
            _ => None,
        }
    }

    /// Smallest value it can plausibly take: the minimum, or mean − 6σ for a normal
    /// (probability 1e-9 of a draw below it).
    pub fn lower_bound(&self) -> f64 {
        match *self {
            Param::Fixed(v) => v,
            Param::Normal { mean, std } => mean - 6.0 * std,
            Param::Uniform { min, .. } => min,
        }
    }

    /// The largest value it can practically take (a normal's mean + 6σ).
    pub fn upper_bound(&self) -> f64 {
        match *self {
            Param::Fixed(v) => v,
            Param::Normal { mean, std } => mean + 6.0 * std,
            Param::Uniform { max, .. } => max,
        }
    }
}

impl From<f64> for Param {
    fn from(v: f64) -> Self {
        Param::Fixed(v)
    }
}

/// Normal with a given 1σ.
pub fn normal(mean: f64, std: f64) -> Param {
    Param::Normal { mean, std }
}

struct ParamVisitor;

impl<'de> Visitor<'de> for ParamVisitor {
    type Value = Param;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number or a table { dist = \"normal\" | \"uniform\" | \"fixed\", ... }")
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Param, E> {
        Ok(Param::Fixed(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Param, E> {
        Ok(Param::Fixed(v as f64))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Param, E> {
        Ok(Param::Fixed(v as f64))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Param, A::Error> {
        let mut dist: Option<String> = None;
        let mut fields: Vec<(String, f64)> = Vec::new();
        while let Some(key) = map.next_key::<String>()? {
            if key == "dist" {
                dist = Some(map.next_value()?);
            } else {
                let v: f64 =
                    map.next_value().map_err(|_| de::Error::custom(format!("`{key}` must be a number")))?;
                if fields.iter().any(|(k, _)| *k == key) {
                    return Err(de::Error::custom(format!("duplicate key `{key}`")));
                }
                fields.push((key, v));
            }
        }
        let dist =
            dist.ok_or_else(|| de::Error::custom("missing `dist` (\"normal\", \"uniform\" or \"fixed\")"))?;
        let take = |fields: &mut Vec<(String, f64)>, k: &str| -> Option<f64> {
            let i = fields.iter().position(|(n, _)| n == k)?;
            Some(fields.remove(i).1)
        };
        let p = match dist.as_str() {
            "fixed" => Param::Fixed(
                take(&mut fields, "value").ok_or_else(|| de::Error::custom("fixed needs `value`"))?,
            ),
            "normal" => {
                let mean =
                    take(&mut fields, "mean").ok_or_else(|| de::Error::custom("normal needs `mean`"))?;
                let std = match (take(&mut fields, "std"), take(&mut fields, "three_sigma")) {
                    (Some(s), None) => s,
                    (None, Some(t)) => t / 3.0,
                    _ => return Err(de::Error::custom("normal needs exactly one of `std`, `three_sigma`")),
                };
                Param::Normal { mean, std }
            }
            "uniform" => {
                let min = take(&mut fields, "min").ok_or_else(|| de::Error::custom("uniform needs `min`"))?;
                let max = take(&mut fields, "max").ok_or_else(|| de::Error::custom("uniform needs `max`"))?;
                Param::Uniform { min, max }
            }
            other => {
                return Err(de::Error::custom(format!(
                    "unknown dist `{other}`: expected \"normal\", \"uniform\" or \"fixed\""
                )));
            }
        };
        if let Some((k, _)) = fields.first() {
            return Err(de::Error::custom(format!("unknown key `{k}` for dist `{dist}`")));
        }
        Ok(p)
    }
}

impl<'de> Deserialize<'de> for Param {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ParamVisitor)
    }
}

impl Serialize for Param {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            Param::Fixed(v) => s.serialize_f64(v),
            Param::Normal { mean, std } => {
                let mut m = s.serialize_map(Some(3))?;
                m.serialize_entry("dist", "normal")?;
                m.serialize_entry("mean", &mean)?;
                m.serialize_entry("std", &std)?;
                m.end()
            }
            Param::Uniform { min, max } => {
                let mut m = s.serialize_map(Some(3))?;
                m.serialize_entry("dist", "uniform")?;
                m.serialize_entry("min", &min)?;
                m.serialize_entry("max", &max)?;
                m.end()
            }
        }
    }
}

/// Largest rotation, rad, that a perturbed attitude's 6σ draw may reach (6 × the Euclidean
/// norm of `std_deg` in radians): the rotation's half angle goes through `mathfn::sincos`, which
/// is accurate for |x| ≤ 200 rad; far beyond it its reduction fails (a rotation of 1e20 rad gave
/// a quaternion of norm 3e42, of 1e50 rad infinities and NaN; std_deg = 1e308 overflows the
/// angle and drew NaN). 400 rad is 64 turns: any spread that wide is a uniform attitude.
pub const MAX_PERTURBATION_6SIGMA_RAD: f64 = 400.0;

/// What makes `q` unusable as an attitude (None: it is one): a non-finite component, a squared
/// norm that overflows (normalising [1e200; 4] gives zeros) or that is zero or subnormal.
pub fn quaternion_problem(q: &[f64; 4]) -> Option<String> {
    if q.iter().any(|c| !c.is_finite()) {
        return Some(format!("quaternion {q:?} is not finite"));
    }
    let n2 = q.iter().map(|c| c * c).sum::<f64>();
    if !n2.is_finite() {
        return Some(format!(
            "quaternion {q:?} is too large to normalise (its squared norm overflows); scale it down"
        ));
    }
    if !n2.is_normal() || n2.sqrt() < 1e-9 {
        return Some(format!("quaternion {q:?} is zero (no attitude)"));
    }
    None
}

/// An attitude parameter (SPEC §6: uniform on SO(3) for attitudes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AttitudeParam {
    /// A fixed quaternion, scalar first; normalised when used.
    Fixed([f64; 4]),
    /// Uniform on SO(3): four normals, normalised.
    Uniform,
    /// `mean` followed by a rotation whose per-axis angles are normal with `std_deg` (body axes).
    Perturbed {
        /// The mean attitude.
        mean: [f64; 4],
        /// 1σ per axis, degrees.
        std_deg: [f64; 3],
    },
}

impl AttitudeParam {
    /// The attitude a run draws, unit norm.
    pub fn sample(&self, ctx: &StreamCtx, path: &str) -> Quat {
        match *self {
            AttitudeParam::Fixed(q) => Quat(q).normalized(),
            AttitudeParam::Uniform => {
                let n = ctx.normals4(path_id(path), 0);
                Quat(n).normalized()
            }
            AttitudeParam::Perturbed { mean, std_deg } => {
                let n = ctx.normals4(path_id(path), 0);
                let d = attmc_reference::nalgebra::Vector3::new(
                    n[0] * std_deg[0].to_radians(),
                    n[1] * std_deg[1].to_radians(),
                    n[2] * std_deg[2].to_radians(),
                );
                Quat::from_rotvec(&d).mul(&Quat(mean).normalized())
            }
        }
    }

    /// Whether the parameter varies between runs.
    pub fn is_dispersed(&self) -> bool {
        !matches!(self, AttitudeParam::Fixed(_))
    }

    /// Problems with the declaration (zero, non-finite or overflowing quaternion; negative std,
    /// or one so large that the perturbation is not computed: see [`MAX_PERTURBATION_6SIGMA_RAD`]).
    pub fn check(&self) -> Option<String> {
        match self {
            AttitudeParam::Fixed(q) => quaternion_problem(q),
            AttitudeParam::Uniform => None,
            AttitudeParam::Perturbed { mean, std_deg } => quaternion_problem(mean).or_else(|| {
                if std_deg.iter().any(|s| !s.is_finite() || *s < 0.0) {
                    return Some(format!("std_deg {std_deg:?} must be finite and non-negative"));
                }
                // A draw rotates by |n ∘ σ| with |n_i| < 6: at most 6·|σ| rad.
                let six_sigma_rad = 6.0 * std_deg.iter().map(|s| s.to_radians().powi(2)).sum::<f64>().sqrt();
                (six_sigma_rad.is_nan() || six_sigma_rad > MAX_PERTURBATION_6SIGMA_RAD).then(|| {
                    format!(
                        "std_deg {std_deg:?} is too large: a 6σ draw rotates by {} rad, more than the \
                         {MAX_PERTURBATION_6SIGMA_RAD} rad a perturbation is computed for (for an \
                         attitude spread over every orientation use {{ dist = \"uniform_attitude\" }})",
                        num(six_sigma_rad)
                    )
                })
            }),
        }
    }
}

#[derive(Deserialize)]
#[serde(untagged)]
enum AttitudeRepr {
    Fixed([f64; 4]),
    Table(AttitudeTable),
}

#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct AttitudeTable {
    dist: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mean: Option<[f64; 4]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    std_deg: Option<[f64; 3]>,
}

impl<'de> Deserialize<'de> for AttitudeParam {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let repr = AttitudeRepr::deserialize(d).map_err(|_| {
            de::Error::custom(
                "expected a quaternion [q0, q1, q2, q3], { dist = \"uniform_attitude\" } or \
                 { dist = \"perturbed\", mean = [q0, q1, q2, q3], std_deg = [x, y, z] }",
            )
        })?;
        match repr {
            AttitudeRepr::Fixed(q) => Ok(AttitudeParam::Fixed(q)),
            AttitudeRepr::Table(t) => match (t.dist.as_str(), t.mean, t.std_deg) {
                ("uniform_attitude", None, None) => Ok(AttitudeParam::Uniform),
                ("perturbed", Some(mean), Some(std_deg)) => Ok(AttitudeParam::Perturbed { mean, std_deg }),
                ("uniform_attitude", _, _) => Err(de::Error::custom("uniform_attitude takes no other keys")),
                ("perturbed", _, _) => Err(de::Error::custom("perturbed needs `mean` and `std_deg`")),
                (other, _, _) => Err(de::Error::custom(format!(
                    "unknown attitude dist `{other}`: expected \"uniform_attitude\" or \"perturbed\""
                ))),
            },
        }
    }
}

impl Serialize for AttitudeParam {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            AttitudeParam::Fixed(q) => q.serialize(s),
            AttitudeParam::Uniform => {
                AttitudeTable { dist: "uniform_attitude".into(), mean: None, std_deg: None }.serialize(s)
            }
            AttitudeParam::Perturbed { mean, std_deg } => {
                AttitudeTable { dist: "perturbed".into(), mean: Some(mean), std_deg: Some(std_deg) }
                    .serialize(s)
            }
        }
    }
}
