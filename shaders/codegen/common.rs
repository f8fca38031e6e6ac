//! Helpers shared by the shader generators.

/// Sum of `terms` in the order the loop form accumulates: ((0 + t0) + t1) + …
pub fn acc(terms: &[String]) -> String {
    let mut s = "real(0.0)".to_string();
    for t in terms {
        s = format!("({s} + {t})");
    }
    s
}
