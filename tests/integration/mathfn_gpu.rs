use attmc_shaders::{Precision, Stage};
use attmc_tests::gpu_or_skip;

/// `quat_mul_dot2` (mathfn.wgsl's TwoProduct, TwoSum and Dot2) over `N` pairs of f32 unit
/// quaternions; input 0 is the run-time 1.0 the error-free transformations are held by.
static DOT2: Stage = Stage {
    name: "test_dot2",
    source: r#"
#import quaternion
@group(0) @binding(0) var<storage, read> inp: array<real>;
@group(0) @binding(1) var<storage, read_write> outp: array<real>;
override WORKGROUP_SIZE: u32 = 64u;
@compute @workgroup_size(WORKGROUP_SIZE)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = (arrayLength(&inp) - 1u) / 8u;
    let i = gid.x;
    if (i >= n) { return; }
    let b = 1u + 8u * i;
    let q = vec4<real>(inp[b], inp[b + 1u], inp[b + 2u], inp[b + 3u]);
    let p = vec4<real>(inp[b + 4u], inp[b + 5u], inp[b + 6u], inp[b + 7u]);
    let r = quat_mul_dot2(q, p, inp[0]);
    for (var c = 0u; c < 4u; c = c + 1u) {
        outp[8u * i + c] = r[0][c];
        outp[8u * i + 4u + c] = r[1][c];
    }
}
"#,
    entry: "main",
};

/// Dot2's bound for the unevaluated pair over four terms: γ₄² Σ|aᵢbᵢ| with γ₄ ≈ 4u, u = 2⁻²⁴
/// (Ogita, Rump & Oishi 2005), an error estimate, not a measurement: what any correct f32
/// TwoProduct/TwoSum chain meets. A TwoSum that loses its error term misses it by 10⁶.
const DOT2_PAIR_F32: f64 = 16.0 * 5.960_464_477_539_063e-8 * 5.960_464_477_539_063e-8;

fn unit_quat(state: &mut u64) -> [f32; 4] {
    let mut next = || {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let q = [next(), next(), next(), next()];
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| (x / n) as f32)
}

/// The error-free transformations hold inside a kernel: each component of `quat_mul_dot2` is
/// its exact dot product to Dot2's bound, for 4 096 random pairs and for the star-tracker
/// sample (mount ⊗ q_BI) where, held only by a multiply with the run-time 1.0, lavapipe's
/// TwoSum of two rounded products returned an error of 0 for −2.2e-8 (docs/validation.md).
#[test]
fn dot2_products_are_exact_to_u_squared_on_the_gpu() {
    let Some(gpu) = gpu_or_skip("dot2_products_are_exact_to_u_squared_on_the_gpu") else { return };
    let mut cases: Vec<([f32; 4], [f32; 4])> = vec![(
        [0.250_096_5, -0.249_996_5, 0.066_999_06, 0.932_986_9],
        [0.185_079_65, 0.282_123, 0.565_713_05, 0.752_410_05],
    )];
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    cases.extend((0..4096).map(|_| (unit_quat(&mut state), unit_quat(&mut state))));
    let mut inp = vec![1.0f32];
    for (q, p) in &cases {
        inp.extend_from_slice(q);
        inp.extend_from_slice(p);
    }
    let pipe = gpu.pipeline_wg(&DOT2, Precision::F32, 64).unwrap();
    let ib = gpu.storage_init("dot2.in", bytemuck::cast_slice(&inp));
    let size = (cases.len() * 8 * 4) as u64;
    let ob = gpu.storage("dot2.out", size);
    let bind = gpu.bind(&pipe, &[(0, &ib), (1, &ob)]);
    gpu.dispatch_1d_wg(&pipe, &bind, cases.len() as u32, 64);
    gpu.wait().unwrap();
    let out: Vec<f32> = bytemuck::pod_collect_to_vec(&gpu.read(&ob, size).unwrap());
    let mut worst = 0.0f64;
    for (i, (q, p)) in cases.iter().enumerate() {
        let (q, p) = (q.map(f64::from), p.map(f64::from));
        let rows = [
            [q[0], -q[1], -q[2], -q[3]],
            [q[1], q[0], q[3], -q[2]],
            [q[2], -q[3], q[0], q[1]],
            [q[3], q[2], -q[1], q[0]],
        ];
        for (c, row) in rows.iter().enumerate() {
            // f32 × f32 products are exact in f64; their sum as a TwoSum pair.
            let (mut hi, mut lo) = (0.0f64, 0.0f64);
            for k in 0..4 {
                let (s, e) = attmc_reference::mathfn::two_sum(hi, row[k] * p[k]);
                hi = s;
                lo += e;
            }
            let mag: f64 = (0..4).map(|k| (row[k] * p[k]).abs()).sum();
            let (gh, gl) = (f64::from(out[8 * i + c]), f64::from(out[8 * i + 4 + c]));
            let err = ((gh - hi) + (gl - lo)).abs() / mag;
            worst = worst.max(err);
            assert!(
                err <= DOT2_PAIR_F32,
                "case {i} component {c}: {gh} + {gl} against {hi} + {lo} ({err:.2e} of Σ|aᵢbᵢ|)"
            );
        }
    }
    eprintln!("dot2 on the GPU: worst pair error {worst:.2e} of Σ|aᵢbᵢ| (bound {DOT2_PAIR_F32:.2e})");
}
