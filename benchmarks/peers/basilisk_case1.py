#!/usr/bin/env python3
"""Peer benchmark: attmc "thesis case 1" as a Basilisk (bsk) Monte Carlo.

What: one Basilisk simulation per Monte Carlo run of the thesis-case-1 workload
(engine/scenarios/thesis-case1.toml, SPEC §2-4) built from stock Basilisk modules, timed so that
its throughput (instance-steps per second, one step = dt = 0.1 s of one run) can be set beside
attmc's.  Only ExecuteSimulation is in "sim_seconds"; building the sim and InitializeSimulation
are "setup_seconds".

Why: a peer figure for what a GNC engineer would get from the usual open-source tool.  It is not
the same work per step as attmc's (see "Differences" below): read the ratio with that in mind.

How:
    python3 -m venv benchmarks/peers/.venv && benchmarks/peers/.venv/bin/pip install bsk numpy
    benchmarks/peers/.venv/bin/python benchmarks/peers/basilisk_case1.py --runs 4 --duration-s 60
    ... --processes 2      # runs split over 2 worker processes (multiprocessing, fork)
    ... --check            # per-run final pointing / UKF errors on stderr

One JSON line goes to stdout.  With --processes P > 1 each worker runs its share sequentially;
sim_seconds (setup_seconds) is then the largest per-worker sum, i.e. the wall time of the
concurrent simulation phase; wall_seconds is the whole campaign including process start.

Per run, at 10 Hz in one task (dt = 0.1 s, spacecraft RK4 = Basilisk's default svIntegratorRK4):
  truth:  spacecraft.Spacecraft (point-mass Earth via simIncludeGravBody, circular 400 km orbit)
          + GravityGradientEffector + extForceTorque (applies the commanded torque)
  control (on the true state, as attmc's default): simpleNav (no errors) -> hillPoint ->
          attTrackingError (sigma_R0R maps Hill to attmc's LVLH: X along track, Z nadir)
          -> mrpFeedback (K, P below, no integral term)
  sensors: imuSensor (gyro: white ARW, constant dispersed bias, dispersed scale factor);
          two starTracker heads (white noise per sensor axis, dispersed misalignment + bias
          folded into the true mount) -> stComm (nominal mounts) -> inertialUKF
  estimator: inertialUKF (6 states: MRP, rate), two star-tracker heads, 10 Hz.
Gains: attmc uses per-axis Kp = 2 J wn^2, Kd = 2 zeta wn J (wn 0.05, zeta 0.7); small-angle
mrpFeedback torque is -(K/4) theta - P omega with *scalar* K, P, so K = 4 Jyy wn^2 = 210 and
P = 2 zeta wn Jyy = 1470 (Jyy = 21000): Y and Z axes get attmc's bandwidth (wn 0.050/0.051,
zeta 0.70/0.72), the light X axis (3000) is stiffer (wn 0.13, zeta 1.85).
Dispersed per run (numpy Generator seeded by (seed, run)): gyro bias N(0, 0.1 deg/h), scale
factor N(0, 100 ppm), noise seeds of the gyro and both heads, each head's misalignment
N(0, 30") and bias (3 sigma 11/8/8") folded into its true mount.  The initial state is case 1's,
undispersed (as in attmc's preset).

Differences from attmc's per-instance step (what this does NOT do):
  - torques: gravity gradient only; no drag, solar pressure or magnetic torque;
  - control: mrpFeedback (scalar gains, MRP error, gyroscopic/reference feed-forward terms)
    instead of eq 2.47's per-axis quaternion PD;
  - gyro: instantaneous rate, not rate-integrating; white ARW + constant bias + scale factor,
    no bias random walk (imuSensor has one Gauss-Markov process: white or walk, not both);
  - star trackers: white noise at the Table 3.2 lowest-rate level (not rate-dependent), no
    low-frequency (orbital-period) error; bias and misalignment as one constant mount error;
  - estimators: one 6-state UKF (MRP, rate; torque-free rate model, star trackers only; the
    gyro is not used while star-tracker data are fresh, i.e. never here) instead of KF (7),
    EKF (7), 27-state calibrating MEKF and SMO side by side;
  - outputs: no per-step metrics, logging or ensemble statistics (attmc computes them).
"""
import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time

import numpy as np
from Basilisk import __version__ as BSK_VERSION
from Basilisk.architecture import messaging
from Basilisk.fswAlgorithms import attTrackingError, hillPoint, inertialUKF, mrpFeedback, stComm
from Basilisk.simulation import (GravityGradientEffector, extForceTorque, imuSensor, simpleNav,
                                 spacecraft, starTracker)
from Basilisk.utilities import RigidBodyKinematics as rbk
from Basilisk.utilities import SimulationBaseClass, macros, simIncludeGravBody

DT_S = 0.1
ARCSEC = math.pi / (180.0 * 3600.0)
J = np.diag([3000.0, 21000.0, 20000.0])                  # eq 4.1
WN, ZETA = 0.05, 0.7
K_MRP = 4.0 * J[1, 1] * WN**2                            # 210
P_MRP = 2.0 * ZETA * WN * J[1, 1]                        # 1470
ALT_M, RE_M = 400e3, 6378.137e3
Q_BL0 = np.array([0.2, 0.3, 0.6, 0.8]) / np.linalg.norm([0.2, 0.3, 0.6, 0.8])  # eq 4.4
W_BL0 = np.array([0.02, 0.02, 0.02])
MOUNTS = [np.array([0.2501, -0.25, 0.067, 0.933]),       # eq 2.4 (q_S0<-B, scalar first)
          np.array([-0.2271, -0.2708, 0.0146, 0.9353])]  # eq 2.5 as printed
ST_NOISE_1SIG = np.array([7.5, 8.4, 7.2]) / 3.0 * ARCSEC  # Table 3.2, lowest-rate row
ST_BIAS_1SIG = np.array([11.0, 8.0, 8.0]) / 3.0 * ARCSEC
ST_MIS_1SIG = 30.0 * ARCSEC
GYRO_ARW = math.sqrt(10.0) * 1e-7                         # rad/s^0.5
GYRO_BIAS_1SIG = 0.1 * math.pi / 180.0 / 3600.0           # 0.1 deg/h
GYRO_SF_1SIG = 100e-6
C_HL = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # Hill axes in LVLH


def small_rot(phi):
    """Passive DCM of a small rotation vector phi (rad)."""
    return np.array(rbk.PRV2C(list(phi)))


def lvlh_dcm(r, v):
    """[LN]: X along track, Y = -orbit normal, Z = nadir (attmc SPEC §1)."""
    z = -np.asarray(r) / np.linalg.norm(r)
    h = np.cross(r, v)
    y = -h / np.linalg.norm(h)
    return np.vstack([np.cross(y, z), y, z])


def build_run(run, seed, duration_s):
    """One Basilisk sim for Monte Carlo run `run`; returns (sim, handles)."""
    rng = np.random.default_rng([seed, run])
    sim = SimulationBaseClass.SimBaseClass()
    task = "case1"
    sim.CreateNewProcess("proc").addTask(sim.CreateNewTask(task, macros.sec2nano(DT_S)))
    keep = []                                             # stand-alone messages must stay alive
    prio = [100]

    def add(model):                                       # execution order = order added
        prio[0] -= 1
        sim.AddModelToTask(task, model, None, prio[0])

    # --- truth: rigid body, point-mass Earth, gravity gradient, commanded torque -------------
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "spaceRider"
    sc.hub.mHub = 5000.0
    sc.hub.IHubPntBc_B = J.tolist()
    grav = simIncludeGravBody.gravBodyFactory()
    earth = grav.createEarth()
    earth.isCentralBody = True
    grav.addBodiesTo(sc)
    a = RE_M + ALT_M
    w0 = math.sqrt(earth.mu / a**3)
    # LVLH = ECI at t = 0 (scenario file): r along -Z_N, v along +X_N.
    sc.hub.r_CN_NInit = [[0.0], [0.0], [-a]]
    sc.hub.v_CN_NInit = [[a * w0], [0.0], [0.0]]
    C_BL = np.array(rbk.EP2C(list(Q_BL0)))                # = [BN] at t = 0
    w_BN = W_BL0 + C_BL @ np.array([0.0, -w0, 0.0])
    sc.hub.sigma_BNInit = [[x] for x in rbk.C2MRP(C_BL)]
    sc.hub.omega_BN_BInit = [[x] for x in w_BN]
    add(sc)
    gg = GravityGradientEffector.GravityGradientEffector()
    gg.ModelTag = "gg"
    gg.addPlanetName(earth.planetName)
    sc.addDynamicEffector(gg)
    ext = extForceTorque.ExtForceTorque()
    ext.ModelTag = "ctrlTorque"
    sc.addDynamicEffector(ext)

    # --- control on the true state ------------------------------------------------------------
    nav = simpleNav.SimpleNav()
    nav.ModelTag = "truthNav"
    nav.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    add(nav)
    ref = hillPoint.hillPoint()
    ref.ModelTag = "hillPoint"
    ref.transNavInMsg.subscribeTo(nav.transOutMsg)
    add(ref)
    err = attTrackingError.attTrackingError()
    err.ModelTag = "attErr"
    err.sigma_R0R = list(rbk.C2MRP(C_HL))                 # R0 = Hill, R = LVLH
    err.attNavInMsg.subscribeTo(nav.attOutMsg)
    err.attRefInMsg.subscribeTo(ref.attRefOutMsg)
    add(err)
    vc = messaging.VehicleConfigMsg().write(messaging.VehicleConfigMsgPayload(ISCPntB_B=J.flatten().tolist()))
    keep.append(vc)
    ctl = mrpFeedback.mrpFeedback()
    ctl.ModelTag = "mrpFeedback"
    ctl.K, ctl.P, ctl.Ki = K_MRP, P_MRP, -1.0
    ctl.guidInMsg.subscribeTo(err.attGuidOutMsg)
    ctl.vehConfigInMsg.subscribeTo(vc)
    add(ctl)
    ext.cmdTorqueInMsg.subscribeTo(ctl.cmdTorqueOutMsg)
    add(ext)
    add(gg)

    # --- sensors: gyro, two star-tracker heads ----------------------------------------------
    imu = imuSensor.ImuSensor()
    imu.ModelTag = "gyro"
    imu.RNGSeed = int(rng.integers(1, 2**31 - 1))
    imu.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    imu.setAMatrixGyro(np.zeros((3, 3)))                  # white noise only (ARW)
    imu.PMatrixGyro = (np.eye(3) * GYRO_ARW / math.sqrt(DT_S)).tolist()
    imu.senRotBias = [[x] for x in rng.normal(0.0, GYRO_BIAS_1SIG, 3)]
    imu.gyroScale = [[1.0 + x] for x in rng.normal(0.0, GYRO_SF_1SIG, 3)]
    add(imu)
    ukf = inertialUKF.inertialUKF()
    ukf.ModelTag = "inertialUKF"
    heads = []
    for h, q in enumerate(MOUNTS):
        C_S0B = np.array(rbk.EP2C(list(q / np.linalg.norm(q))))
        mis = rng.normal(0.0, ST_MIS_1SIG, 3)
        bias = rng.normal(0.0, ST_BIAS_1SIG, 3)
        st = starTracker.StarTracker()
        st.ModelTag = f"str{h + 1}"
        st.RNGSeed = int(rng.integers(1, 2**31 - 1))
        st.scStateInMsg.subscribeTo(sc.scStateOutMsg)
        st.dcm_CB = (small_rot(bias) @ small_rot(mis) @ C_S0B).tolist()  # true mount
        st.setAMatrix(np.zeros((3, 3)))                   # white noise per sample
        st.PMatrix = (C_S0B.T @ np.diag(ST_NOISE_1SIG)).tolist()  # sensor-axis sigmas, body frame
        st.walkBounds = [[0.0]] * 3
        add(st)
        com = stComm.stComm()
        com.ModelTag = f"stComm{h + 1}"
        com.dcm_BP = C_S0B.T.flatten().tolist()           # nominal mount
        com.stSensorInMsg.subscribeTo(st.sensorOutMsg)
        add(com)
        sd = inertialUKF.STMessage()
        sd.noise = (np.eye(3) * (10.0 * ARCSEC / 4.0) ** 2).flatten().tolist()  # MRP ~ angle/4
        sd.stInMsg.subscribeTo(com.stAttOutMsg)
        heads.append(sd)
        keep += [st, com]
    ukf.STDatasStruct.STMessages = heads
    ukf.STDatasStruct.numST = len(heads)
    ukf.alpha, ukf.beta, ukf.kappa, ukf.switchMag = 0.02, 2.0, 0.0, 1.2
    ukf.stateInit = [0.0] * 6                             # identity vs LVLH (= ECI at t = 0), rest
    ukf.covarInit = np.diag([0.5**2] * 3 + [0.05**2] * 3).flatten().tolist()
    ukf.qNoise = np.diag([1e-10] * 3 + [2e-3**2] * 3).flatten().tolist()  # rate: unmodelled torques
    lp = inertialUKF.LowPassFilterData()
    lp.hStep, lp.omegCutoff = DT_S, 15.0 / (2.0 * math.pi)
    ukf.gyroFilt = [lp, lp, lp]
    # inertialUKF reads gyros only from an AccDataMsg buffer, which no stock module writes, and
    # only when no star-tracker sample is fresh (never here): it gets an empty buffer, no wheels.
    empties = [messaging.AccDataMsg().write(messaging.AccDataMsgPayload()),
               messaging.RWSpeedMsg().write(messaging.RWSpeedMsgPayload()),
               messaging.RWArrayConfigMsg().write(messaging.RWArrayConfigMsgPayload(numRW=0))]
    keep += empties
    ukf.gyrBuffInMsg.subscribeTo(empties[0])
    ukf.rwSpeedsInMsg.subscribeTo(empties[1])
    ukf.rwParamsInMsg.subscribeTo(empties[2])
    ukf.massPropsInMsg.subscribeTo(vc)
    add(ukf)

    sim.ConfigureStopTime(macros.sec2nano(duration_s))
    sim.InitializeSimulation()
    return sim, dict(sc=sc, ukf=ukf, keep=keep, grav=grav)


def final_errors(h):
    """(attitude error vs LVLH target, UKF attitude error) in degrees / arcsec, |rate| error."""
    s = h["sc"].scStateOutMsg.read()
    C_BN = np.array(rbk.MRP2C(list(s.sigma_BN)))
    C_BL = C_BN @ lvlh_dcm(np.array(s.r_BN_N), np.array(s.v_BN_N)).T
    ang = lambda C: math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(C) - 1.0) / 2.0))))
    e = h["ukf"].navStateOutMsg.read()
    C_est = np.array(rbk.MRP2C(list(e.sigma_BN)))
    dw = np.linalg.norm(np.array(e.omega_BN_B) - np.array(s.omega_BN_B))
    return ang(C_BL), ang(C_est @ C_BN.T) * 3600.0, dw


def run_chunk(args):
    """Run the Monte Carlo runs `runs` sequentially; per-run setup and execute times."""
    runs, seed, duration_s, check = args
    out = []
    for r in runs:
        t0 = time.perf_counter()
        sim, h = build_run(r, seed, duration_s)
        t1 = time.perf_counter()
        sim.ExecuteSimulation()
        t2 = time.perf_counter()
        out.append((r, t1 - t0, t2 - t1, final_errors(h) if check else None))
        del sim, h
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--processes", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--check", action="store_true", help="final errors per run on stderr")
    a = ap.parse_args()
    # Basilisk's C message layer prints to stdout (two "unwritten STAttMsg" notices per run, from
    # inertialUKF's Reset reading the star-tracker messages before their first write): send fd 1
    # to stderr and keep a private handle on the real stdout for the one JSON line.
    sys.stdout.flush()
    json_out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    steps = int(round(a.duration_s / DT_S))
    procs = max(1, min(a.processes, a.runs))
    chunks = [(list(range(p, a.runs, procs)), a.seed, a.duration_s, a.check) for p in range(procs)]
    t0 = time.perf_counter()
    if procs == 1:
        results = [run_chunk(chunks[0])]
    else:
        with mp.get_context("fork").Pool(procs) as pool:
            results = pool.map(run_chunk, chunks)
    wall = time.perf_counter() - t0
    sim_s = max(sum(x[2] for x in res) for res in results)
    setup_s = max(sum(x[1] for x in res) for res in results)
    both_s = max(sum(x[1] + x[2] for x in res) for res in results)
    if a.check:
        for res in results:
            for r, su, ex, (th, ukf_as, dw) in res:
                print(f"run {r}: setup {su:.3f} s, execute {ex:.3f} s; t = {a.duration_s:g} s: "
                      f"pointing error vs LVLH {th:.4f} deg, UKF attitude error {ukf_as:.1f} arcsec, "
                      f"UKF rate error {dw:.2e} rad/s", file=sys.stderr)
    print(json.dumps({
        "peer": "basilisk", "bsk": BSK_VERSION, "runs": a.runs, "duration_s": a.duration_s,
        "dt_s": DT_S, "steps_per_run": steps, "processes": procs,
        "sim_seconds": sim_s, "setup_seconds": setup_s,
        "setup_seconds_per_run": sum(x[1] for res in results for x in res) / a.runs,
        "instance_steps_per_s": a.runs * steps / sim_s,
        "instance_steps_per_s_incl_setup": a.runs * steps / both_s,
        "wall_seconds": wall,
    }), file=json_out, flush=True)


if __name__ == "__main__":
    main()
