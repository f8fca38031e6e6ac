#!/usr/bin/env python3
"""llvmpipe probes: WGSL micro-kernels of the MEKF head update's covariance work (27 states,
attitude block + misalignment + low-frequency columns of head 0), written into DIR (default
/tmp/attmc-probes) for benchmarks/src/bin/kernel_probe.rs; results in benchmarks/README.md.

  a_loops        loops over a function-scope P (the loop form that mekf_cov.wgsl writes out)
  b_unrolled     every loop written out, P in 729 scalars
  c_storage_soa  loops, P read and written in the storage buffer, element e of i at e*n + i
  d_storage_aos  loops, P in the storage buffer, instance i at i*729
  *_wgN          the same with N invocations per workgroup; *_f64 in f64

Run: python3 benchmarks/probes/gen_probes.py [DIR] && benchmarks/probes/run_probes.sh [DIR]
"""
import os, re, sys
OUT = sys.argv[1] if len(sys.argv) > 1 else "/tmp/attmc-probes"
os.makedirs(OUT, exist_ok=True)
N=27; MIS0=9; LF0=15
hdr = """
@group(0) @binding(0) var<storage, read> u: vec4<u32>;
@group(0) @binding(1) var<storage, read_write> pbuf: array<f32>;
"""
A = hdr + """
fn inverse3(m: array<f32, 9>) -> array<f32, 9> {
    let a = m[0]; let b = m[1]; let c = m[2]; let d = m[3]; let e = m[4]; let f = m[5]; let g = m[6]; let h = m[7]; let i = m[8];
    let A = e * i - f * h; let B = -(d * i - f * g); let C = d * h - e * g;
    let det = a * A + b * B + c * C; let r = 1.0 / det;
    return array<f32, 9>(A * r, -(b * i - c * h) * r, (b * f - c * e) * r, B * r, (a * i - c * g) * r, -(a * f - c * d) * r, C * r, -(a * h - b * g) * r, (a * e - b * d) * r);
}
fn update(p: ptr<function, array<f32, 729>>, mm: array<f32, 9>) {
    var pht: array<f32, 81>;
    for (var i = 0u; i < 27u; i = i + 1u) {
        for (var r = 0u; r < 3u; r = r + 1u) {
            var acc: f32 = 0.0;
            for (var c = 0u; c < 3u; c = c + 1u) { acc = acc + (*p)[i * 27u + c] * mm[r * 3u + c]; }
            acc = acc + (*p)[i * 27u + 9u + r];
            acc = acc + (*p)[i * 27u + 15u + r];
            pht[i * 3u + r] = acc;
        }
    }
    var s: array<f32, 9>;
    for (var r = 0u; r < 3u; r = r + 1u) {
        for (var q = 0u; q < 3u; q = q + 1u) {
            var acc: f32 = 0.0;
            for (var c = 0u; c < 3u; c = c + 1u) { acc = acc + mm[r * 3u + c] * pht[c * 3u + q]; }
            acc = acc + pht[(9u + r) * 3u + q];
            acc = acc + pht[(15u + r) * 3u + q];
            s[r * 3u + q] = acc;
        }
        s[r * 4u] = s[r * 4u] + 1e-9;
    }
    let sinv = inverse3(s);
    var k: array<f32, 81>;
    for (var i = 0u; i < 27u; i = i + 1u) {
        for (var c = 0u; c < 3u; c = c + 1u) {
            var acc: f32 = 0.0;
            for (var d = 0u; d < 3u; d = d + 1u) { acc = acc + pht[i * 3u + d] * sinv[d * 3u + c]; }
            k[i * 3u + c] = acc;
        }
    }
    var ks: array<f32, 81>;
    for (var i = 0u; i < 27u; i = i + 1u) {
        for (var c = 0u; c < 3u; c = c + 1u) {
            ks[i * 3u + c] = k[i * 3u] * s[c] + k[i * 3u + 1u] * s[3u + c] + k[i * 3u + 2u] * s[6u + c];
        }
    }
    for (var i = 0u; i < 27u; i = i + 1u) {
        for (var j = 0u; j < 27u; j = j + 1u) {
            var khp_ij: f32 = 0.0; var khp_ji: f32 = 0.0; var ksk: f32 = 0.0;
            for (var c = 0u; c < 3u; c = c + 1u) {
                khp_ij = khp_ij + k[i * 3u + c] * pht[j * 3u + c];
                khp_ji = khp_ji + k[j * 3u + c] * pht[i * 3u + c];
                ksk = ksk + ks[i * 3u + c] * k[j * 3u + c];
            }
            (*p)[i * 27u + j] = (*p)[i * 27u + j] - khp_ij - khp_ji + ksk;
        }
    }
    for (var i = 0u; i < 27u; i = i + 1u) {
        for (var j = i + 1u; j < 27u; j = j + 1u) {
            let v = 0.5 * ((*p)[i * 27u + j] + (*p)[j * 27u + i]);
            (*p)[i * 27u + j] = v; (*p)[j * 27u + i] = v;
        }
    }
}
@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= u.x) { return; }
    var p: array<f32, 729>;
    for (var e = 0u; e < 729u; e = e + 1u) { p[e] = pbuf[i * 729u + e]; }
    let mm = array<f32, 9>(0.9, 0.1, 0.0, -0.1, 0.9, 0.05, 0.0, -0.05, 1.0);
    for (var rep = 0u; rep < u.y; rep = rep + 1u) { update(&p, mm); }
    for (var e = 0u; e < 729u; e = e + 1u) { pbuf[i * 729u + e] = p[e]; }
}
"""
def gen_B():
    L=[hdr, "@compute @workgroup_size(64)\nfn main(@builtin(global_invocation_id) gid: vec3<u32>) {\n    let i = gid.x;\n    if (i >= u.x) { return; }\n    let base = i * 729u;\n"]
    P=lambda a,b: f"p{a}_{b}"
    for a in range(N):
        for b in range(N):
            L.append(f"    var {P(a,b)}: f32 = pbuf[base + {a*N+b}u];\n")
    mm=[0.9,0.1,0.0,-0.1,0.9,0.05,0.0,-0.05,1.0]
    L.append("    for (var rep = 0u; rep < u.y; rep = rep + 1u) {\n")
    for i in range(N):
        for r in range(3):
            e = "0.0"
            for c in range(3): e = f"({e} + {P(i,c)} * {mm[r*3+c]!r})"
            e = f"(({e} + {P(i,MIS0+r)}) + {P(i,LF0+r)})"
            L.append(f"        let h{i}_{r} = {e};\n")
    for r in range(3):
        for q in range(3):
            e="0.0"
            for c in range(3): e=f"({e} + {mm[r*3+c]!r} * h{c}_{q})"
            e=f"(({e} + h{MIS0+r}_{q}) + h{LF0+r}_{q})"
            if r==q: e=f"({e} + 1e-9)"
            L.append(f"        let s{r}{q} = {e};\n")
    L.append("""        let ia = s11 * s22 - s12 * s21; let ib = -(s10 * s22 - s12 * s20); let ic = s10 * s21 - s11 * s20;
        let rdet = 1.0 / (s00 * ia + s01 * ib + s02 * ic);
        let v00 = ia * rdet; let v01 = -(s01 * s22 - s02 * s21) * rdet; let v02 = (s01 * s12 - s02 * s11) * rdet;
        let v10 = ib * rdet; let v11 = (s00 * s22 - s02 * s20) * rdet; let v12 = -(s00 * s12 - s02 * s10) * rdet;
        let v20 = ic * rdet; let v21 = -(s00 * s21 - s01 * s20) * rdet; let v22 = (s00 * s11 - s01 * s10) * rdet;
""")
    for i in range(N):
        for c in range(3):
            e="0.0"
            for d in range(3): e=f"({e} + h{i}_{d} * v{d}{c})"
            L.append(f"        let k{i}_{c} = {e};\n")
    for i in range(N):
        for c in range(3):
            L.append(f"        let ks{i}_{c} = k{i}_0 * s0{c} + k{i}_1 * s1{c} + k{i}_2 * s2{c};\n")
    for i in range(N):
        for j in range(N):
            a="0.0"; b="0.0"; s="0.0"
            for c in range(3):
                a=f"({a} + k{i}_{c} * h{j}_{c})"; b=f"({b} + k{j}_{c} * h{i}_{c})"; s=f"({s} + ks{i}_{c} * k{j}_{c})"
            L.append(f"        {P(i,j)} = (({P(i,j)} - {a}) - {b}) + {s};\n")
    for i in range(N):
        for j in range(i+1,N):
            L.append(f"        {{ let v = 0.5 * ({P(i,j)} + {P(j,i)}); {P(i,j)} = v; {P(j,i)} = v; }}\n")
    L.append("    }\n")
    for a in range(N):
        for b in range(N):
            L.append(f"    pbuf[base + {a*N+b}u] = {P(a,b)};\n")
    L.append("}\n")
    return "".join(L)
B = gen_B()
def put(name, text):
    open(os.path.join(OUT, name), "w").write(text)
put("a_loops.wgsl", A)
put("b_unrolled.wgsl", B)
C = A.replace("fn update(p: ptr<function, array<f32, 729>>, mm: array<f32, 9>) {", "fn update(i0: u32, mm: array<f32, 9>) {\n    let n = u.x;")
C = re.sub(r"\(\*p\)\[([^\]]+)\]", lambda m: f"pbuf[({m.group(1)}) * n + i0]", C)
C = C.replace("""    var p: array<f32, 729>;
    for (var e = 0u; e < 729u; e = e + 1u) { p[e] = pbuf[i * 729u + e]; }""", "")
C = C.replace("update(&p, mm); }", "update(i, mm); }")
C = C.replace("""    for (var e = 0u; e < 729u; e = e + 1u) { pbuf[i * 729u + e] = p[e]; }""", "")
put("c_storage_soa.wgsl", C)
put("d_storage_aos.wgsl", C.replace("* n + i0]", "+ i0 * 729u]"))
for wg in (8, 16, 32, 128, 256):
    put(f"a_loops_wg{wg}.wgsl", A.replace("@workgroup_size(64)", f"@workgroup_size({wg})"))
    put(f"b_unrolled_wg{wg}.wgsl", B.replace("@workgroup_size(64)", f"@workgroup_size({wg})"))
put("a_loops_f64.wgsl", A.replace("f32", "f64"))
put("b_unrolled_f64.wgsl", B.replace("f32", "f64"))
