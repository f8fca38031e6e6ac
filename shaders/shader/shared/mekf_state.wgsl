// The MEKF's state as the GPU stores it (reference: cpu-reference/src/mekf.rs `Mekf`), a
// module of its own so that the run stage reads it without composing the covariance algebra
// of mekf_cov.wgsl (2.8 s of naga parsing at every start).

/// Host twin: attmc::gpu::MekfGpu.
struct MekfGpu {
    initialised: real,
    q: array<real, 4>,
    q_lo: array<real, 4>,
    bias: array<real, 3>,
    scale: array<real, 3>,
    mis: array<real, 6>,
    lf_a: array<real, 6>,
    lf_b: array<real, 6>,
    bias_lo: array<real, 3>,
    scale_lo: array<real, 3>,
    mis_lo: array<real, 6>,
    lf_a_lo: array<real, 6>,
    lf_b_lo: array<real, 6>,
    w: array<real, 3>,
    /// P = p + p_lo, its upper triangle packed by rows (constants::mekf_p_index).
    p: array<real, MEKF_P_LEN>,
    p_lo: array<real, MEKF_P_LEN>,
}
