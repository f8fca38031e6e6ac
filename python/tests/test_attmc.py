"""The Python package against the `attmc` binary: the same arguments give the same tables.

ATTMC_BIN names the binary (scripts/test: target/ci/attmc). The GPU test needs a Vulkan
adapter; without one it fails, unless ATTMC_ALLOW_NO_GPU=1 (then it is skipped, loudly).
"""

import _thread
import os
import subprocess
import threading
import time

import numpy as np
import pandas as pd
import pytest

import attmc

BIN = os.environ.get("ATTMC_BIN", "attmc")


def cli(*args):
    subprocess.run([BIN, *args, "--quiet"], check=True)


def read(path):
    # The Python parser: the exact f64 of each field (float()), as the library parses it.
    return pd.read_csv(path, engine="python")


def same(frame, path):
    """`frame` holds exactly the values of the CSV file at `path` (NaN where a field is empty)."""
    want = read(path)
    assert list(frame.columns) == list(want.columns)
    assert len(frame) == len(want)
    for c in want.columns:
        a, b = frame[c].to_numpy(), want[c].to_numpy()
        if a.dtype.kind in "fi" and b.dtype.kind in "fi":
            np.testing.assert_array_equal(a.astype(np.float64), b.astype(np.float64), err_msg=c)
        else:
            assert list(a) == list(b), c


def test_a_campaign_gives_the_tables_attmc_run_writes(tmp_path):
    args = dict(runs=3, duration_s=20, seed=9, backend="cpu", progress=False)
    r = attmc.run("thesis-case2", **args)
    cli("run", "--scenario", "thesis-case2", "--runs", "3", "--duration", "20", "--seed", "9",
        "--backend", "cpu", "--trace-runs", "1", "--out", str(tmp_path / "cli"))
    same(r.stats, tmp_path / "cli" / "stats.csv")
    same(r.runs, tmp_path / "cli" / "runs.csv")
    assert r.stats["t_s"].dtype == np.float64 and r.stats["count"].dtype == np.int64
    assert r.manifest["runs"] == 3 and r.manifest["backend"] == "cpu"
    # One run's trace: timeseries.csv's rows of that run.
    t = r.trace(1)
    want = read(tmp_path / "cli" / "timeseries.csv")
    assert list(t.columns) == list(want.columns)
    np.testing.assert_array_equal(t.to_numpy(np.float64), want.to_numpy(np.float64))
    with pytest.raises(ValueError, match="run"):
        r.trace(3)
    # save(): the directory attmc run writes, file for file; never over a directory in use.
    saved = r.save(tmp_path / "py")
    cli_files = sorted(f for f in os.listdir(tmp_path / "cli") if f != "timeseries.csv")
    assert sorted(os.listdir(saved)) == cli_files
    same(read(os.path.join(saved, "stats.csv")), tmp_path / "cli" / "stats.csv")
    with pytest.raises(FileExistsError):
        r.save(tmp_path / "cli")


def test_a_sweep_gives_the_points_attmc_sweep_writes(tmp_path):
    s = attmc.sweep("thesis-case1", params={"smo.switching_gain": [1e-3, 1e-1]},
                    runs=2, duration_s=20, seed=3, backend="cpu", progress=False)
    cli("sweep", "--scenario", "thesis-case1", "--param", "smo.switching_gain=1e-3,1e-1",
        "--runs", "2", "--duration", "20", "--seed", "3", "--backend", "cpu", "--out", str(tmp_path / "cli"))
    same(s.points, tmp_path / "cli" / "points.csv")
    assert set(s.best) >= {"att_rms_mean_arcsec", "divergence_rate"}
    assert all(b is None or b in (0, 1) for b in s.best.values())
    assert s.pareto and set(s.pareto) <= {0, 1}


def test_bad_input_raises_value_error_naming_the_field():
    d = attmc.scenario("thesis-case1")
    assert d["gyro"]["rate_hz"] == 10.0
    assert attmc.check(d)["gyro"]["rate_hz"] == 10.0
    d["gyro"]["rate_hz"] = -5.0
    with pytest.raises(ValueError, match="gyro.rate_hz"):
        attmc.check(d)
    with pytest.raises(ValueError, match="gyro.rate_hz"):
        attmc.run(d, duration_s=1, backend="cpu", progress=False)
    with pytest.raises(ValueError, match="gyro.rate_hz"):
        attmc.run("thesis-case1", duration_s=1, backend="cpu", set={"gyro.rate_hz": -5}, progress=False)
    with pytest.raises(ValueError, match="no-such-scenario"):
        attmc.scenario("no-such-scenario")
    with pytest.raises(ValueError, match="backend"):
        attmc.run(backend="tpu", progress=False)


def test_settings_apply_as_attmc_run_set_does(tmp_path):
    r = attmc.run("thesis-case1", runs=2, duration_s=10, backend="cpu", set={"gyro.rate_hz": 5},
                  estimators=["ekf", "smo"], progress=False)
    cli("run", "--runs", "2", "--duration", "10", "--backend", "cpu", "--set", "gyro.rate_hz=5",
        "--estimators", "ekf,smo", "--out", str(tmp_path / "cli"))
    same(r.stats, tmp_path / "cli" / "stats.csv")
    assert set(r.stats["estimator"]) == {"ekf", "smo", "control"}


def test_ctrl_c_stops_a_campaign_and_leaves_nothing_behind():
    before = set(os.listdir(os.environ.get("TMPDIR", "/tmp")))
    threading.Timer(1.0, _thread.interrupt_main).start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        attmc.run("thesis-case1", runs=2000, duration_s=600, backend="cpu", progress=False)
    # It stops at the next check (between chunks of runs), not after the 2000 runs (~10 min).
    assert time.monotonic() - t0 < 60
    after = set(os.listdir(os.environ.get("TMPDIR", "/tmp")))
    assert not {f for f in after - before if f.startswith("attmc-run-")}
    # The next campaign runs (the stop request is withdrawn).
    assert len(attmc.run(duration_s=2, backend="cpu", progress=False).runs) == 1


def test_the_gpu_gives_the_reference_statistics_within_the_validate_tolerance():
    try:
        g = attmc.run("thesis-case1", runs=8, duration_s=30, estimators="ekf,smo", backend="gpu",
                      progress=False)
    except RuntimeError as e:
        if os.environ.get("ATTMC_ALLOW_NO_GPU") == "1":
            pytest.skip(f"SKIPPED (ATTMC_ALLOW_NO_GPU=1): no GPU adapter: {e}")
        raise AssertionError(f"no GPU adapter ({e}): install mesa-vulkan-drivers, or set ATTMC_ALLOW_NO_GPU=1")
    c = attmc.run("thesis-case1", runs=8, duration_s=30, estimators="ekf,smo", backend="cpu", progress=False)
    assert g.manifest["backend"] == "gpu"
    key = ["t_s", "estimator", "metric"]
    m = g.stats.merge(c.stats, on=key, suffixes=("_gpu", "_cpu"))
    assert len(m) == len(c.stats)
    err = m[(m["metric"] == "att_err_arcsec") & (m["t_s"] >= 10)]
    rel = (err["mean_gpu"] - err["mean_cpu"]).abs() / err["mean_cpu"].abs()
    assert rel.max() <= attmc._attmc.ATT_REL_F32, rel.max()
