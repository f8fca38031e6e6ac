//! proptest strategies for the model's inputs: unit quaternions, rotation vectors, rates.

use crate::quaternion::Quat;
use nalgebra::Vector3;
use proptest::prelude::*;

/// A unit quaternion, uniformly spread (normalised Gaussian-like box sample, rejected near 0).
pub fn unit_quat() -> impl Strategy<Value = Quat> {
    [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0]
        .prop_filter("away from zero", |q| q.iter().map(|c| c * c).sum::<f64>() > 0.01)
        .prop_map(|q| Quat(q).normalized())
}

/// A vector with components in [−m, m].
pub fn rotvec(m: f64) -> impl Strategy<Value = Vector3<f64>> {
    [-m..m, -m..m, -m..m].prop_map(|v| Vector3::new(v[0], v[1], v[2]))
}
