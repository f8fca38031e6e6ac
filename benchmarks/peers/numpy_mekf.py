#!/usr/bin/env python3
"""Peer benchmark: a numpy-vectorised 27-state MEKF over N independent instances.

What: the same filter as cpu-reference/src/mekf.rs (twin shaders/shader/shared/mekf.wgsl) --
  error state δθ 0..3, gyro bias 3..6, gyro scale factor 6..9, misalignment of heads 1, 2 at
  9..15, low-frequency oscillator pairs (a, b) of heads 1, 2 at 15..27 -- written the way a
  competent Python/numpy user would: arrays shaped (N, ...), batched `@` (np.matmul) and
  np.linalg.inv, a dense Φ = I + F dt + ½ F² dt² (N, 27, 27), dense Φ P Φᵀ + Q and the textbook
  Joseph update (I − KH) P (I − KH)ᵀ + K R Kᵀ, all in float64. No sparsity is hand-exploited.
  Per step (dt = 0.1 s, gyro and both heads at 10 Hz): gyro propagation of q with the bias- and
  scale-corrected rate, oscillator rotation, covariance propagation, then two 3-component head
  updates (residual rotation vector, H 3×27, S, K, Joseph, correction of every state).
Why: a throughput peer for the engine's MEKF ("what would numpy on this machine do"), see
  benchmarks/README.md.
Inputs: synthetic truth (slow pitch rotation at the orbital rate 1.13e-3 rad/s plus small
  per-instance wobble), gyro = (1 + k) ω + β + noise, heads = δq_noise ⊗ δq_lf ⊗ δq_mis ⊗
  mount ⊗ q_BI (SPEC §3 defaults), generated per step outside the timed region.
How to run (venv in this folder: python3 -m venv .venv && .venv/bin/pip install numpy):
  .venv/bin/python numpy_mekf.py --instances 1000 --steps 20 [--warmup 2] [--check]
  Prints one JSON line on stdout; --check also prints the final attitude error to stderr and
  asserts that the filter stayed finite and sane. Set OPENBLAS_NUM_THREADS to pin BLAS threads.
  Memory: a few (N, 27, 27) f64 temporaries at a time; peak RSS 2.6 GB measured at N = 1e5.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

NX, LF0, HEADS, M = 27, 15, 2, 3        # error states, first oscillator state, heads, meas dim
DT = 0.1                                # s, gyro and star-tracker period
W0 = 1.13e-3                            # rad/s, orbital rate (oscillator frequency)
AS = np.pi / 180 / 3600                 # one arcsecond in rad
SIGMA_V, SIGMA_U = np.sqrt(10) * 1e-7, np.sqrt(10) * 1e-10   # gyro ARW, RRW (SPEC §3)
# Nominal mounts q_S0←B, SPEC eq 2.4 / 2.5 as printed (scalar first), normalised.
MOUNTS = np.array([[0.2501, -0.25, 0.067, 0.933], [-0.2271, -0.2708, 0.0146, 0.9353]])
MOUNTS /= np.linalg.norm(MOUNTS, axis=1, keepdims=True)
ST_SIGMA = np.array([7.5, 8.4, 7.2]) / 3 * AS   # head noise 1σ (Table 3.2, < 0.1 deg/s row)
LF_SIGMA = np.array([4.5, 2.5, 2.5]) / 3 * AS   # head low-frequency error RMS (Table 3.1)
# Filter tuning: the reference defaults (cpu-reference/src/params.rs).
P0_ATT, P0_BIAS, P0_SCALE, P0_MIS, LF_VAR = 1e-4, 5e-7, 1e-4, 1.5e-4, 1e-11


# ---- quaternions, scalar first, product of SPEC eq 2.30, all batched over leading axes ----
def qmul(q, p):
    q0, v, p0, w = q[..., :1], q[..., 1:], p[..., :1], p[..., 1:]
    return np.concatenate([q0 * p0 - np.sum(v * w, -1, keepdims=True),
                           q0 * w + p0 * v - np.cross(v, w)], -1)


def qconj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def qnormalize(q):
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def from_rotvec(phi):
    a = np.linalg.norm(phi, axis=-1, keepdims=True)     # sin(a/2)/a = ½ sinc(a / 2π)
    return np.concatenate([np.cos(0.5 * a), 0.5 * np.sinc(a / (2 * np.pi)) * phi], -1)


def to_rotvec(q):
    q = np.where(q[..., :1] < 0, -q, q)                 # q0 ≥ 0 hemisphere
    v = q[..., 1:]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return 2 * np.arctan2(n, q[..., :1]) / np.where(n > 0, n, 1.0) * v


def skew(v):
    s = np.zeros(v.shape[:-1] + (3, 3))
    s[..., 0, 1], s[..., 0, 2], s[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    s[..., 1, 0], s[..., 2, 0], s[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return s


def to_matrix(q):
    """Passive attitude matrix A(q) = (q0² − |v|²) I + 2 v vᵀ − 2 q0 [v×] (SPEC eq 2.32)."""
    q0, v = q[..., 0, None, None], q[..., 1:]
    return ((q0 ** 2 - np.sum(v * v, -1)[..., None, None]) * np.eye(3)
            + 2 * v[..., :, None] * v[..., None, :] - 2 * q0 * skew(v))


def angle_between(q, p):
    d = qmul(q, qconj(p))
    return 2 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))


# ---- synthetic truth and sensors ----
class Truth:
    def __init__(self, n, rng):
        self.rng, self.n, self.t = rng, n, 0.0
        self.q = qnormalize(rng.standard_normal((n, 4)))              # random initial q_BI
        self.bias = rng.standard_normal((n, 3)) * 0.1 * np.pi / 180 / 3600  # 0.1 deg/h
        self.scale = rng.standard_normal((n, 3)) * 1e-4                # 100 ppm
        self.mis = from_rotvec(rng.standard_normal((HEADS, n, 3)) * 30 * AS)
        self.lf_phase = rng.uniform(0, 2 * np.pi, (HEADS, n, 3))
        self.wobble = rng.standard_normal((n, 3)) * 2e-4              # rad/s, small extra rates
        self.wobble_phase = rng.uniform(0, 2 * np.pi, (n, 3))

    def heads(self):
        """Measured q_SI of both heads at the current time, shape (HEADS, N, 4)."""
        lf = from_rotvec(np.sqrt(2) * LF_SIGMA * np.sin(W0 * self.t + self.lf_phase))
        noise = from_rotvec(self.rng.standard_normal((HEADS, self.n, 3)) * ST_SIGMA)
        return qmul(noise, qmul(lf, qmul(self.mis, qmul(MOUNTS[:, None, :], self.q))))

    def step(self):
        """Advance one step; return (gyro sample, head measurements) at its end."""
        w = self.wobble * np.sin(2 * np.pi * 0.01 * self.t + self.wobble_phase)
        w[:, 1] -= W0                                                 # nadir pitch rotation
        self.q = qnormalize(qmul(from_rotvec(w * DT), self.q))       # w is the mean rate
        bias_next = self.bias + SIGMA_U * np.sqrt(DT) * self.rng.standard_normal((self.n, 3))
        sigma = np.sqrt(SIGMA_V ** 2 / DT + SIGMA_U ** 2 * DT / 12)
        gyro = ((1 + self.scale) * w + 0.5 * (self.bias + bias_next)
                + sigma * self.rng.standard_normal((self.n, 3)))
        self.bias, self.t = bias_next, self.t + DT
        return gyro, self.heads()


# ---- the filter ----
class BatchedMekf:
    def __init__(self, n):
        self.n = n
        self.I = np.eye(NX)
        self.R = np.diag(ST_SIGMA ** 2)                    # fixed head noise (rate < 0.1 deg/s)
        q = np.zeros((NX, NX))                             # process noise (reference form)
        for i in range(3):
            q[i, i] = SIGMA_V ** 2 * DT + SIGMA_U ** 2 * DT ** 3 / 3
            q[i, 3 + i] = q[3 + i, i] = -0.5 * SIGMA_U ** 2 * DT ** 2
            q[3 + i, 3 + i] = SIGMA_U ** 2 * DT          # misalignment random walk: 0
        self.Q = q
        p0 = np.r_[[P0_ATT ** 2] * 3, [P0_BIAS ** 2] * 3, [P0_SCALE ** 2] * 3,
                   [P0_MIS ** 2] * 6, [LF_VAR] * 12]
        self.P0 = np.diag(p0)
        self.initialised = False

    def initialise(self, heads):
        """At the first measurement: q from head 1 and its nominal mount, P = P0."""
        n = self.n
        self.q = qnormalize(qmul(qconj(MOUNTS[0]), heads[0]))
        self.bias, self.scale, self.w = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        self.mis, self.lfa, self.lfb = (np.zeros((n, HEADS, 3)) for _ in range(3))
        self.P = np.repeat(self.P0[None], n, axis=0)
        self.initialised = True

    def propagate(self, gyro):
        n = self.n
        w = (gyro - self.bias) / (1 + self.scale)
        self.w = w
        self.q = qnormalize(qmul(from_rotvec(w * DT), self.q))
        c, s = np.cos(W0 * DT), np.sin(W0 * DT)
        self.lfa, self.lfb = self.lfa * c + self.lfb * s, self.lfb * c - self.lfa * s
        F = np.zeros((n, NX, NX))
        F[:, 0:3, 0:3] = -skew(w)
        F[:, 0:3, 3:6] = -np.eye(3)
        F[:, [0, 1, 2], [6, 7, 8]] = -w
        for h in range(HEADS):
            a = LF0 + 6 * h
            F[:, a:a + 3, a + 3:a + 6] = W0 * np.eye(3)
            F[:, a + 3:a + 6, a:a + 3] = -W0 * np.eye(3)
        phi = F @ F                                         # Φ = I + F dt + ½ F² dt²
        phi *= 0.5 * DT ** 2
        phi += F * DT
        phi += self.I
        del F
        self.P = phi @ self.P @ phi.mT
        self.P += self.Q

    def update(self, h, q_meas):
        n = self.n
        corr = qmul(from_rotvec(self.lfa[:, h]), from_rotvec(self.mis[:, h]))
        cm = qmul(corr, MOUNTS[h])
        z = to_rotvec(qmul(q_meas, qconj(qmul(cm, self.q))))     # residual rotation vector
        H = np.zeros((n, M, NX))
        H[:, :, 0:3] = to_matrix(cm)
        H[:, :, 9 + 3 * h:12 + 3 * h] = np.eye(3)
        H[:, :, LF0 + 6 * h:LF0 + 6 * h + 3] = np.eye(3)
        PHt = self.P @ H.mT
        S = H @ PHt + self.R
        K = PHt @ np.linalg.inv(S)
        dx = (K @ z[..., None])[..., 0]
        A = self.I - K @ H
        self.P = A @ self.P @ A.mT                           # Joseph form
        self.P += K @ self.R @ K.mT
        del A
        self.P = 0.5 * (self.P + self.P.mT)
        self.q = qnormalize(qmul(from_rotvec(dx[:, 0:3]), self.q))
        self.bias += dx[:, 3:6]
        self.scale += dx[:, 6:9]
        self.mis += dx[:, 9:15].reshape(n, HEADS, 3)
        self.lfa += dx[:, LF0:LF0 + 12].reshape(n, HEADS, 6)[:, :, :3]
        self.lfb += dx[:, LF0:LF0 + 12].reshape(n, HEADS, 6)[:, :, 3:]

    def step(self, gyro, heads):
        if not self.initialised:
            self.initialise(heads)
            return
        self.propagate(gyro)
        for h in range(HEADS):
            self.update(h, heads[h])


def dense_flops(n=NX, m=M, heads=HEADS):
    """Flops of the dense matrix work per instance-step as written above (mm = 2abc per
    (a×b)(b×c) product; elementwise ops 1 flop each; 3×3 inverse ≈ 45; quaternion and state
    arithmetic, ~0.5k flops, not counted)."""
    def mm(a, b, c):
        return 2 * a * b * c
    prop = mm(n, n, n) + 3 * n * n + 2 * mm(n, n, n) + n * n      # F², Φ, Φ P Φᵀ, + Q
    upd = (mm(n, n, m) + mm(m, n, m) + m * m + 45                 # P Hᵀ, S, S⁻¹
           + mm(n, m, m) + mm(n, m, 1)                              # K, dx
           + mm(n, m, n) + n * n + 2 * mm(n, n, n)                 # I − KH, A P Aᵀ
           + mm(n, m, m) + mm(n, m, n) + n * n + 2 * n * n)        # K R Kᵀ, add, symmetrise
    return prop + heads * upd


def blas_name():
    try:
        b = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        return f"{b.get('name', '?')} {b.get('version', '')}".strip()
    except Exception:
        return "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, required=True)
    ap.add_argument("--steps", type=int, required=True, help="timed steps")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps, incl. initialisation")
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    assert args.warmup >= 1, "the first step initialises the filter"
    rng = np.random.default_rng(args.seed)
    truth, mekf = Truth(args.instances, rng), BatchedMekf(args.instances)
    mekf.step(None, truth.heads())                          # step 0: initialisation
    elapsed = 0.0
    for k in range(1, args.warmup + args.steps):
        gyro, heads = truth.step()                          # input generation: not timed
        t0 = time.perf_counter()
        mekf.step(gyro, heads)
        if k >= args.warmup:
            elapsed += time.perf_counter() - t0
    threads = os.environ.get("OPENBLAS_NUM_THREADS") or os.environ.get("OMP_NUM_THREADS")
    n_steps = args.instances * args.steps
    print(json.dumps({
        "peer": "numpy-mekf", "instances": args.instances, "steps": args.steps,
        "seconds": elapsed, "instance_steps_per_s": n_steps / elapsed if elapsed > 0 else None,
        "numpy": np.__version__, "blas": blas_name(), "threads": threads or "default",
        "flops_per_instance_step": dense_flops()}))
    if args.check:
        err = angle_between(mekf.q, truth.q) / AS
        state = [mekf.q, mekf.bias, mekf.scale, mekf.mis, mekf.lfa, mekf.lfb, mekf.P]
        finite = all(np.isfinite(x).all() for x in state)
        diag = np.diagonal(mekf.P, axis1=1, axis2=2)
        sig3 = 3 * np.sqrt(diag[:, :3].sum(1)) / AS
        print(f"check: t = {truth.t:.1f} s, attitude error mean {err.mean():.2f}\" "
              f"max {err.max():.2f}\" (3σ of P ≈ {sig3.mean():.2f}\"), finite {finite}",
              file=sys.stderr)
        assert finite, "non-finite filter state"
        assert (diag > 0).all(), "non-positive covariance diagonal"
        assert err.max() < 300, "attitude error not small"


if __name__ == "__main__":
    main()
