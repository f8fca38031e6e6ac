//! Constants shared by the reference and the shaders, defined once.
//!
//! Each constant here is also emitted as WGSL by [`wgsl_source`], which the `attmc-shaders`
//! crate prepends to every shader, so the two sides can never disagree on a value. Floating-point
//! constants become WGSL abstract floats and are rounded once to the shader's precision (f32 or f64),
//! exactly as `x as f32` rounds them here.

macro_rules! shared_constants {
    ($( $(#[doc = $doc:literal])* $kind:ident $name:ident = $value:expr; )*) => {
        $( $(#[doc = $doc])* pub const $name: shared_constants!(@ty $kind) = $value; )*

        /// Every shared constant as a WGSL declaration, in definition order.
        pub fn wgsl_source() -> String {
            let mut s = String::from("// Generated from attmc-reference/src/constants.rs; do not edit.\n");
            $( s.push_str(&shared_constants!(@wgsl $kind $name)); )*
            s
        }

        /// Names of every shared constant (used by tests that check the WGSL side uses them).
        pub const NAMES: &[&str] = &[$(stringify!($name)),*];
    };
    (@ty f64) => { f64 };
    (@ty u32) => { u32 };
    (@wgsl f64 $name:ident) => { format!("const {} = {:?};\n", stringify!($name), $name) };
    (@wgsl u32 $name:ident) => { format!("const {}: u32 = {}u;\n", stringify!($name), $name) };
}

shared_constants! {
    // ---- Philox4x32-10 (Salmon et al. 2011, Random123) ----
    /// Philox 4x32 multiplier for lanes 0/1.
    u32 PHILOX_M0 = 0xD251_1F53;
    /// Philox 4x32 multiplier for lanes 2/3.
    u32 PHILOX_M1 = 0xCD9E_8D57;
    /// Philox key increment (golden ratio).
    u32 PHILOX_W0 = 0x9E37_79B9;
    /// Philox key increment (sqrt(3) − 1).
    u32 PHILOX_W1 = 0xBB67_AE85;
    /// Philox rounds.
    u32 PHILOX_ROUNDS = 10;

    // ---- Random streams (SPEC §7): counter word 3 ----
    /// Stream of the per-run dispersion draws (scenario parameters, sensor realisations).
    u32 STREAM_DISPERSION = 0;
    /// Stream of the gyro noise (angle random walk and rate random walk).
    u32 STREAM_GYRO = 1;
    /// Stream of star-tracker head 0's high-frequency noise; head h uses STREAM_STR_HEAD0 + h.
    u32 STREAM_STR_HEAD0 = 2;
    /// Most star-tracker heads an instance may carry (SPEC §3: two, a third optional).
    u32 MAX_HEADS = 3;

    // ---- Uniform conversion (SPEC §7) ----
    /// 2^-24: the uniform is ((u >> 8) + 0.5) · 2^-24.
    f64 TWO_POW_M24 = 5.960464477539063e-8;

    // ---- Elementary functions built from + − × ÷ sqrt (SPEC §7, §8) ----
    /// ln 2, high part (Cody–Waite split: exact when multiplied by an exponent below 2^11 in f64).
    f64 LN2_HI = 0.693145751953125;
    /// ln 2 − LN2_HI.
    f64 LN2_LO = 1.4286068203094173e-6;
    /// 1/ln 2, to pick the exponent of exp.
    f64 INV_LN2 = std::f64::consts::LOG2_E;
    /// √½, the lower end of the reduced range of `ln`.
    f64 SQRT_HALF = std::f64::consts::FRAC_1_SQRT_2;
    /// 2π.
    f64 TWO_PI = std::f64::consts::TAU;
    /// π/2.
    f64 HALF_PI = std::f64::consts::FRAC_PI_2;
    /// 2/π, to pick the quadrant of an angle in radians.
    f64 TWO_OVER_PI = std::f64::consts::FRAC_2_PI;
    /// π/2 split in three for Cody–Waite reduction; each part has at most 17 significant bits
    /// so that k·part is exact for |k| < 2^7 in f32 and |k| < 2^36 in f64.
    f64 HALF_PI_A = 1.5707855224609375;
    /// Second part of π/2.
    f64 HALF_PI_B = 1.0804273188114166e-5;
    /// Remainder of π/2.
    f64 HALF_PI_C = 6.077100506506192e-11;

    // ---- Polynomial coefficients (Taylor; exact rationals rounded once to f64) ----
    /// cos Taylor coefficient of x^2: (−1)^1/2!.
    f64 COS_C2 = -0.5;
    /// sin Taylor coefficient of x^3: (−1)^1/3!.
    f64 SIN_C3 = -0.16666666666666666;
    /// cos Taylor coefficient of x^4: (−1)^2/4!.
    f64 COS_C4 = 0.041666666666666664;
    /// sin Taylor coefficient of x^5: (−1)^2/5!.
    f64 SIN_C5 = 0.008333333333333333;
    /// cos Taylor coefficient of x^6: (−1)^3/6!.
    f64 COS_C6 = -0.001388888888888889;
    /// sin Taylor coefficient of x^7: (−1)^3/7!.
    f64 SIN_C7 = -0.0001984126984126984;
    /// cos Taylor coefficient of x^8: (−1)^4/8!.
    f64 COS_C8 = 2.48015873015873e-05;
    /// sin Taylor coefficient of x^9: (−1)^4/9!.
    f64 SIN_C9 = 2.7557319223985893e-06;
    /// cos Taylor coefficient of x^10: (−1)^5/10!.
    f64 COS_C10 = -2.755731922398589e-07;
    /// sin Taylor coefficient of x^11: (−1)^5/11!.
    f64 SIN_C11 = -2.505210838544172e-08;
    /// cos Taylor coefficient of x^12: (−1)^6/12!.
    f64 COS_C12 = 2.08767569878681e-09;
    /// sin Taylor coefficient of x^13: (−1)^6/13!.
    f64 SIN_C13 = 1.6059043836821613e-10;
    /// cos Taylor coefficient of x^14: (−1)^7/14!.
    f64 COS_C14 = -1.1470745597729725e-11;
    /// sin Taylor coefficient of x^15: (−1)^7/15!.
    f64 SIN_C15 = -7.647163731819816e-13;
    /// cos Taylor coefficient of x^16: (−1)^8/16!.
    f64 COS_C16 = 4.779477332387385e-14;
    /// sin Taylor coefficient of x^17: (−1)^8/17!.
    f64 SIN_C17 = 2.8114572543455206e-15;

    // ---- Small rotations (quaternion::rotvec_parts, quaternion::rotate_compensated) ----
    /// Squared size below which a small rotation's factors near 1 come from their series: |v|²
    /// (= sin²(θ/2)) of a rotation quaternion in `rotvec_parts`, |φ|² in `rotate_compensated`.
    /// At the limit (θ ≈ 0.02 rad, |φ| = 0.01 rad) the first term left out is below 1e-21 of
    /// the factor: f64-exact.
    f64 SMALL_ROTATION_MAX_SQ = 1e-4;
    /// asin Taylor coefficient of x^3: 1/6 (asin x / x − 1 = x²/6 + 3x⁴/40 + 5x⁶/112 + 35x⁸/1152 + …).
    f64 ASIN_C3 = 0.16666666666666666;
    /// asin Taylor coefficient of x^5: 3/40.
    f64 ASIN_C5 = 0.075;
    /// asin Taylor coefficient of x^7: 5/112.
    f64 ASIN_C7 = 0.044642857142857144;
    /// asin Taylor coefficient of x^9: 35/1152.
    f64 ASIN_C9 = 0.030381944444444444;

    // ---- exp: Taylor coefficients 1/n! ----
    /// exp Taylor coefficient 1/2!.
    f64 EXP_C2 = 0.5;
    /// exp Taylor coefficient 1/3!.
    f64 EXP_C3 = 0.16666666666666666;
    /// exp Taylor coefficient 1/4!.
    f64 EXP_C4 = 0.041666666666666664;
    /// exp Taylor coefficient 1/5!.
    f64 EXP_C5 = 0.008333333333333333;
    /// exp Taylor coefficient 1/6!.
    f64 EXP_C6 = 0.001388888888888889;
    /// exp Taylor coefficient 1/7!.
    f64 EXP_C7 = 0.0001984126984126984;
    /// exp Taylor coefficient 1/8!.
    f64 EXP_C8 = 2.48015873015873e-05;
    /// exp Taylor coefficient 1/9!.
    f64 EXP_C9 = 2.7557319223985893e-06;
    /// exp Taylor coefficient 1/10!.
    f64 EXP_C10 = 2.755731922398589e-07;
    /// exp Taylor coefficient 1/11!.
    f64 EXP_C11 = 2.505210838544172e-08;
    /// exp Taylor coefficient 1/12!.
    f64 EXP_C12 = 2.08767569878681e-09;
    /// exp Taylor coefficient 1/13!.
    f64 EXP_C13 = 1.6059043836821613e-10;
    /// exp Taylor coefficient 1/14!.
    f64 EXP_C14 = 1.1470745597729725e-11;
    /// exp Taylor coefficient 1/15!.
    f64 EXP_C15 = 7.647163731819816e-13;
    /// exp Taylor coefficient 1/16!.
    f64 EXP_C16 = 4.779477332387385e-14;
    /// 1/3: atanh series coefficient of s^2 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_3 = 0.3333333333333333;
    /// 1/5: atanh series coefficient of s^4 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_5 = 0.2;
    /// 1/7: atanh series coefficient of s^6 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_7 = 0.14285714285714285;
    /// 1/9: atanh series coefficient of s^8 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_9 = 0.1111111111111111;
    /// 1/11: atanh series coefficient of s^10 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_11 = 0.09090909090909091;
    /// 1/13: atanh series coefficient of s^12 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_13 = 0.07692307692307693;
    /// 1/15: atanh series coefficient of s^14 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_15 = 0.06666666666666667;
    /// 1/17: atanh series coefficient of s^16 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_17 = 0.058823529411764705;
    /// 1/19: atanh series coefficient of s^18 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_19 = 0.05263157894736842;
    /// 1/21: atanh series coefficient of s^20 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_21 = 0.047619047619047616;
    /// 1/23: atanh series coefficient of s^22 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_23 = 0.043478260869565216;
    /// 1/25: atanh series coefficient of s^24 in ln m = 2s·Σ s^2k/(2k+1).
    f64 INV_25 = 0.04;

    // ---- The MEKF's error state (SPEC §4; mekf.rs, mekf.wgsl, shaders/codegen/mekf_cov.rs) ----
    /// Error states: δθ (3), gyro bias (3), scale factors (3), misalignment of the calibrated
    /// heads (3 each), then each calibrated head's low-frequency oscillator (6 each).
    u32 MEKF_N = 27;
    /// Heads whose misalignment and low-frequency error the MEKF estimates.
    u32 MEKF_CAL_HEADS = 2;
    /// First low-frequency oscillator state (head h's six start at MEKF_LF0 + 6 h).
    u32 MEKF_LF0 = 9 + 3 * MEKF_CAL_HEADS;
    /// Entries of the MEKF covariance as the GPU stores it: the upper triangle, packed by rows
    /// ([`mekf_p_index`]); P is exactly symmetric (mekf::add_increment adds the same rounded
    /// value at (i, j) and (j, i)), so the lower triangle is never stored.
    u32 MEKF_P_LEN = MEKF_N * (MEKF_N + 1) / 2;

    // ---- GPU stage buffers (shaders/*.wgsl; the host sizes and reads them with these) ----
    /// Truth record (truth_step.wgsl `truth_record`, the truth stage's trace, the tail of a
    /// pipeline trace record): q_BI, 4 reals from here.
    u32 TR_Q_BI = 0;
    /// Truth record: ω_BI, rad/s (3).
    u32 TR_W_BI = 4;
    /// Truth record: 1 when a gyro sample ends the step, else 0.
    u32 TR_GYRO_VALID = 7;
    /// Truth record: the gyro sample, rad/s (3; zero without a sample).
    u32 TR_GYRO = 8;
    /// Truth record: head 0's block, valid flag then q_SI (4); head h's at TR_HEAD0 + TR_HEAD_STRIDE·h.
    u32 TR_HEAD0 = 11;
    /// Truth record: reals per head block.
    u32 TR_HEAD_STRIDE = 5;
    /// Truth record: gyro bias β, rad/s (3).
    u32 TR_GYRO_BIAS = TR_HEAD0 + TR_HEAD_STRIDE * MAX_HEADS;
    /// Truth record: control torque applied over the step, N·m (3).
    u32 TR_CONTROL = TR_GYRO_BIAS + 3;
    /// Reals per step of a truth record.
    u32 TRACE_WIDTH = TR_CONTROL + 3;
    /// Estimates at the head of a pipeline trace record: the KF's x = [q; ω] (7).
    u32 EST_KF_X = 0;
    /// Estimates: the EKF's x = [q; ω] (7).
    u32 EST_EKF_X = 7;
    /// Estimates: the SMO's q_BL (4).
    u32 EST_SMO_Q = 14;
    /// Estimates: the SMO's ω (3).
    u32 EST_SMO_W = 18;
    /// Estimates: the MEKF's q̂_BI (4).
    u32 EST_MEKF_Q = 21;
    /// Estimates: the MEKF's last corrected rate (3).
    u32 EST_MEKF_W = 25;
    /// Estimates: 1 once the MEKF is initialised.
    u32 EST_MEKF_ON = 28;
    /// Estimates: the variance of the attitude error about body x, y, z (rad²) of the KF,
    /// the EKF and the MEKF in turn (3 each; run.rs `metrics_at`'s σ before the square root).
    u32 EST_ATT_VAR = EST_MEKF_ON + 1;
    /// Estimates: the MEKF's calibration states, gyro bias (rad/s, 3), scale factors (3) and
    /// the calibrated heads' misalignments (rad, 3 each; mekf.rs state order).
    u32 EST_MEKF_CAL = EST_ATT_VAR + 9;
    /// Estimates: the diagonal of the MEKF's P at those states' rows (3..3 + 3·(2 + heads)).
    u32 EST_MEKF_CAL_VAR = EST_MEKF_CAL + 3 * (2 + MEKF_CAL_HEADS);
    /// Reals per step of the estimates at the head of a pipeline trace record.
    u32 ESTIMATES_TRACE_WIDTH = EST_MEKF_CAL_VAR + 3 * (2 + MEKF_CAL_HEADS);
    /// Reals per instance-step in the pipeline stage's trace: the estimates, then the truth
    /// record of the same step.
    u32 PIPELINE_TRACE_WIDTH = ESTIMATES_TRACE_WIDTH + TRACE_WIDTH;
    /// Storage workspace reals per instance of the 27-state NEES solve: the packed upper
    /// triangle of a 27×27 matrix ([`mekf_p_index`]; the entries below the first block of rows,
    /// updated) and the error vector (the host sizes the buffer with it).
    u32 RUN_WORK = RUN_WORK_E + MEKF_N;
    /// Offset of the error vector in the NEES workspace (after the matrix).
    u32 RUN_WORK_E = MEKF_P_LEN;
    /// Metric columns per logged sample (run.rs `N_METRICS`): attitude error, rate error and
    /// NEES of each estimator, the MEKF's bias, scale-factor and misalignment errors and
    /// attitude NEES, the per-axis blocks of [`RUN_COL_AXES`] and [`RUN_COL_CAL`], then the
    /// controller's true pointing error.
    u32 RUN_N_METRICS = RUN_COL_CAL + 24 + 1;
    /// First per-axis column (run.rs `axis_column`): per estimator (bank order) six columns,
    /// its signed attitude error about body x, y, z, then its own 1σ about them.
    u32 RUN_COL_AXES = 17;
    /// First column of the MEKF's calibration states per axis (run.rs `cal_column`): for the
    /// gyro bias, the scale factor and each calibrated head's misalignment, six columns, the
    /// signed error (estimate − truth) per axis, then the filter's 1σ.
    u32 RUN_COL_CAL = RUN_COL_AXES + 24;

    // ---- Quantile sketch of the ensemble statistics (metrics.rs `QuantileSketch`) ----
    /// Mantissa bits a bucket keeps: 2^6 = 64 buckets per octave, so every value of a bucket
    /// lies within 1/128 = 0.78 % of the bucket's midpoint.
    u32 SKETCH_SUB_BITS = 6;
    /// |x| < 2^-SKETCH_OCTAVE0 (1.2e-38, f32's smallest normal number) falls in the zero bucket.
    u32 SKETCH_OCTAVE0 = 126;
    /// Key of the zero bucket: a value's key is this plus its magnitude's bucket, minus it for
    /// a negative value, so that keys ascend with the values. The magnitude's buckets reach
    /// (1023 + SKETCH_OCTAVE0) · 2^SKETCH_SUB_BITS + 2^SKETCH_SUB_BITS (f64's largest octave).
    u32 SKETCH_ZERO_KEY = (1024 + SKETCH_OCTAVE0) << SKETCH_SUB_BITS;

    // ---- Units of the metrics (SPEC §5) ----
    /// Arcseconds per radian.
    f64 ARCSEC_PER_RAD = 180.0 * 3600.0 / std::f64::consts::PI;
    /// Degrees per radian.
    f64 DEG_PER_RAD = 180.0 / std::f64::consts::PI;
}

/// Stream of a sweep's Latin-hypercube draws (host only: the shaders never read it), clear of
/// the per-run streams 0 … STREAM_STR_HEAD0 + MAX_HEADS − 1.
pub const STREAM_SWEEP_LHS: u32 = 16;

/// Index of P(i, j) (either order) in the packed upper triangle of [`MEKF_P_LEN`] entries: row
/// r holds P(r, r … N−1) and starts at r (2N − r + 1) / 2. The layout of `MekfGpu` (p, p_lo),
/// of the generated covariance algebra (shaders/codegen/mekf_cov.rs) and of the run stage's
/// NEES workspace (shaders/codegen/run_nees.rs); the WGSL gets its literals (and the table
/// `MEKF_P_DIAG` of run_nees.wgsl).
pub const fn mekf_p_index(i: usize, j: usize) -> usize {
    let (r, c) = if i <= j { (i, j) } else { (j, i) };
    r * (2 * MEKF_N as usize - r + 1) / 2 + (c - r)
}

/// Whether the MEKF's D = Φ − I moves state i's row: δθ (0..3) and the oscillators
/// (MEKF_LF0..MEKF_N). Shared with the covariance generator (shaders/codegen/mekf_cov.rs).
pub fn mekf_moved_by_propagation(i: usize) -> bool {
    !(3..MEKF_LF0 as usize).contains(&i)
}

/// Whether the MEKF's propagation increment has a term at (i, j): a row or column D moves, or
/// a diagonal of Q (bias 3..6, misalignments 9..MEKF_LF0) outside them; the entries its TwoSum
/// visits (mekf.rs `propagation_increment`, the generated `mekf_cov_propagate`).
pub fn mekf_propagation_touches(i: usize, j: usize) -> bool {
    mekf_moved_by_propagation(i)
        || mekf_moved_by_propagation(j)
        || (i == j && ((3..6).contains(&i) || (9..MEKF_LF0 as usize).contains(&i)))
}

/// Veltkamp's splitting factor 2^⌈p/2⌉ + 1 for f64 (p = 53): `mathfn::split` and the f64
/// shaders' `REAL_SPLIT` (SPEC §8).
pub const VELTKAMP_SPLIT_F64: f64 = 134_217_729.0;
/// The same for f32 (p = 24), the f32 shaders' `REAL_SPLIT`.
pub const VELTKAMP_SPLIT_F32: f64 = 4_097.0;

/// Gravitational parameter of the Earth, m³/s² (SPEC §2).
pub const EARTH_MU_M3_S2: f64 = 3.986004418e14;
/// Equatorial radius of the Earth, m (SPEC §2).
pub const EARTH_RADIUS_M: f64 = 6_378_137.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_constants_sum_to_their_value() {
        assert_eq!(LN2_HI + LN2_LO, std::f64::consts::LN_2);
        let half_pi = HALF_PI_A + HALF_PI_B + HALF_PI_C;
        assert!((half_pi - std::f64::consts::FRAC_PI_2).abs() < 1e-16);
        assert_eq!(TWO_PI, 2.0 * std::f64::consts::PI);
        assert_eq!(TWO_POW_M24, 2f64.powi(-24));
        assert_eq!(SQRT_HALF, std::f64::consts::FRAC_1_SQRT_2);
    }

    #[test]
    fn cody_waite_parts_are_short() {
        // A part with at most 17 significant bits times an integer below 2^7 is exact in f32.
        for part in [HALF_PI_A, HALF_PI_B] {
            let bits = part.abs().to_bits() & ((1u64 << 52) - 1);
            assert!(bits.trailing_zeros() >= 52 - 16, "{part} has too many bits");
        }
        let hi_bits = LN2_HI.to_bits() & ((1u64 << 52) - 1);
        assert!(hi_bits.trailing_zeros() >= 52 - 16);
    }

    /// The packed index visits 0 … MEKF_P_LEN − 1 once each, in row order over the upper
    /// triangle, and is symmetric.
    #[test]
    fn packed_covariance_index_is_a_bijection_onto_the_upper_triangle() {
        let n = MEKF_N as usize;
        let mut next = 0;
        for i in 0..n {
            for j in i..n {
                assert_eq!(mekf_p_index(i, j), next, "({i}, {j})");
                assert_eq!(mekf_p_index(j, i), next);
                next += 1;
            }
        }
        assert_eq!(next, MEKF_P_LEN as usize);
    }

    #[test]
    fn wgsl_source_declares_every_constant() {
        let src = wgsl_source();
        for name in NAMES {
            assert!(src.contains(&format!("const {name}")), "{name} missing");
        }
        assert!(src.contains("const STREAM_GYRO: u32 = 1u;"));
    }
}
