"""attmc from Python: Monte Carlo campaigns and sweeps of spacecraft attitude estimation, with
results as pandas DataFrames.

The functions call the attmc library (the Rust extension ``attmc._attmc``), never the CLI: the
same engine, the same numbers. A campaign runs with the GIL released; Ctrl-C stops it (a
``KeyboardInterrupt`` once the running block has stopped) and leaves nothing behind.

    import attmc
    r = attmc.run("thesis-case2", runs=20, duration_s=300, backend="cpu")
    r.stats.query("estimator == 'mekf' and metric == 'att_err_x_arcsec'")
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import tempfile
import tomllib
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np
import pandas as pd

from . import _attmc


def _private_runtime_dir() -> None:
    """Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" where that
    directory is missing (containers, CI, ssh sessions): a process without a usable one gets a
    private `$TMPDIR/attmc-runtime-<uid>` (mode 700), the rule of engine/src/main.rs."""
    d = os.environ.get("XDG_RUNTIME_DIR")
    if d and os.path.isabs(d) and os.path.isdir(d) or not hasattr(os, "getuid"):
        return
    path = os.path.join(tempfile.gettempdir(), f"attmc-runtime-{os.getuid()}")
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return
    st = os.lstat(path)
    if stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and st.st_mode & 0o077 == 0:
        os.environ["XDG_RUNTIME_DIR"] = path


_private_runtime_dir()

__all__ = ["scenario", "check", "run", "sweep", "Result", "SweepResult"]

Scenario = Union[str, os.PathLike, Mapping[str, Any]]


def scenario(name_or_path: Union[str, os.PathLike]) -> Dict[str, Any]:
    """The scenario ``name_or_path`` (an embedded preset such as ``"thesis-case1"``, or a TOML
    file) as a dict with the fields of ``attmc scenario show`` (SI units, named in the keys:
    ``duration_s``, ``rate_hz``, …). Raises ``ValueError`` naming the field of a bad file."""
    return tomllib.loads(_attmc.scenario_toml(os.fspath(name_or_path)))


def check(s: Mapping[str, Any]) -> Dict[str, Any]:
    """Check a scenario dict with the checks of ``attmc scenario check``: ``ValueError`` with
    every problem, each naming its field; else the scenario as attmc reads it (defaults
    filled in)."""
    return tomllib.loads(_attmc.check_json(_to_json(s)))


def _to_json(s: Mapping[str, Any]) -> str:
    def plain(v: Any) -> Any:
        if isinstance(v, Mapping):
            return {str(k): plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple, np.ndarray)):
            return [plain(x) for x in v]
        if isinstance(v, np.generic):
            return v.item()
        return v

    return json.dumps(plain(s), allow_nan=False)


def _source(s: Scenario) -> tuple[str, bool]:
    """(text, is_json) for the extension: a name or path as is, a dict as JSON."""
    if isinstance(s, Mapping):
        return _to_json(s), True
    return os.fspath(s), False


def _settings(set: Optional[Mapping[str, Any]]) -> List[str]:
    """``{"gyro.rate_hz": 5}`` as ``attmc run --set`` takes it (``gyro.rate_hz=5``)."""
    out = []
    for path, value in (set or {}).items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, (list, tuple, np.ndarray)):
            text = "[" + ", ".join(repr(float(x)) if not isinstance(x, str) else json.dumps(x) for x in value) + "]"
        elif isinstance(value, str):
            text = value
        else:
            text = repr(value.item() if isinstance(value, np.generic) else value)
        out.append(f"{path}={text}")
    return out


def _estimators(estimators: Union[None, str, Sequence[str]]) -> Optional[str]:
    if estimators is None or isinstance(estimators, str):
        return estimators
    return ",".join(estimators)


def _frame(columns: Mapping[str, Any]) -> pd.DataFrame:
    """A DataFrame of the extension's columns: numbers as float64 numpy arrays (the counters
    as int64), text as object columns."""
    data = {}
    for name, values in columns.items():
        if values and isinstance(values[0], str):
            data[name] = values
        else:
            a = np.asarray(values, dtype=np.float64)
            if name in ("count", "excluded", "run", "step", "point") and np.isfinite(a).all():
                a = a.astype(np.int64)
            data[name] = a
    return pd.DataFrame(data, columns=list(columns))


class Result:
    """A finished campaign, as ``attmc run`` leaves it.

    ``stats``: stats.csv (per logged time × estimator × metric; ``t_s`` in s, metric units in
    the metric's name); ``runs``: runs.csv (per run: its draws and each estimator's summary);
    ``manifest``: manifest.json as a dict; ``trace(run)``: one run's every step
    (timeseries.csv's columns); ``save(dir)``: the directory ``attmc run`` writes."""

    def __init__(self, out: Dict[str, Any], tmp: tempfile.TemporaryDirectory, seed: int):
        self.stats: pd.DataFrame = _frame(out["stats"])
        self.runs: pd.DataFrame = _frame(out["runs"])
        with open(os.path.join(tmp.name, "manifest.json"), encoding="utf-8") as f:
            self.manifest: Dict[str, Any] = json.load(f)
        self._tmp = tmp
        self._seed = seed
        self._backend = out["backend"]
        self._precision = out["precision"]
        self._scenario_toml = out["scenario_toml"]

    def trace(self, run: int = 0) -> pd.DataFrame:
        """Run ``run``'s every step (truth, sensors, each estimator's estimate, errors and σ per
        axis), computed again on the backend and in the precision the campaign ran in; the
        columns of timeseries.csv (``attmc run --trace-runs``)."""
        n = len(self.runs)
        if not 0 <= run < n:
            raise ValueError(f"run: {run} is not a run of this campaign (0..{n - 1})")
        return _frame(_attmc.run_trace(self._scenario_toml, self._seed, run, self._backend, self._precision))

    def save(self, dir: Union[str, os.PathLike]) -> str:
        """Write the campaign's directory (stats.csv, runs.csv, campaign.json, plots/,
        report.html, manifest.json) to ``dir``, which must not exist or be empty; returns its
        path. A failure leaves ``dir`` as it was."""
        dest = os.path.abspath(os.fspath(dir))
        if os.path.exists(dest) and (not os.path.isdir(dest) or os.listdir(dest)):
            raise FileExistsError(f"{dest}: exists and is not an empty directory")
        parent = os.path.dirname(dest)
        os.makedirs(parent, exist_ok=True)
        staging = tempfile.mkdtemp(prefix=".attmc-save-", dir=parent)
        try:
            shutil.copytree(self._tmp.name, staging, dirs_exist_ok=True)
            if os.path.isdir(dest):
                os.rmdir(dest)
            os.rename(staging, dest)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        return dest

    def __repr__(self) -> str:
        m = self.manifest
        how = "the f64 reference" if self._backend == "cpu" else f"the GPU ({m.get('precision', '?')})"
        return f"<attmc.Result {m.get('scenario_name', '?')}: {len(self.runs)} runs on {how}>"


class SweepResult:
    """A finished sweep: ``points`` (points.csv: each point's parameter values and, per
    estimator run, the ranking criteria), ``best`` (criterion → best point index, ``None``
    when no point qualifies), ``pareto`` (the points on the Pareto front) for the estimator
    ranked; ``save(dir)`` writes the directory ``attmc sweep`` writes."""

    def __init__(self, out: Dict[str, Any], tmp: tempfile.TemporaryDirectory):
        self.points: pd.DataFrame = _frame(out["points"])
        self.best: Dict[str, Optional[int]] = dict(out["best"])
        self.pareto: List[int] = list(out["pareto"])
        self._tmp = tmp

    save = Result.save

    def __repr__(self) -> str:
        return f"<attmc.SweepResult {len(self.points)} points, Pareto front {self.pareto}>"


def run(
    scenario: Scenario = "thesis-case1",
    runs: int = 1,
    duration_s: Optional[float] = None,
    seed: int = 1,
    estimators: Union[None, str, Sequence[str]] = None,
    backend: str = "auto",
    precision: str = "f32",
    set: Optional[Mapping[str, Any]] = None,
    progress: bool = True,
) -> Result:
    """Run a campaign as ``attmc run`` does: ``runs`` runs of ``scenario`` (a preset name, a
    TOML path or a scenario dict) for ``duration_s`` seconds (default: the scenario's), seeded
    with ``seed``; ``estimators`` the ones computed (``"ekf,smo"`` or a list; default the
    scenario's); ``backend`` ``"auto"``, ``"cpu"`` (the f64 reference) or ``"gpu"``;
    ``precision`` the GPU's ``"f32"`` or ``"f64"``; ``set`` overrides of any field
    (``{"gyro.rate_hz": 5}``, the rules of ``--set``); ``progress`` writes runs done to
    stderr. Bad input raises ``ValueError`` naming the field."""
    text, is_json = _source(scenario)
    tmp = tempfile.TemporaryDirectory(prefix="attmc-run-")
    try:
        out = _attmc.run(
            text, is_json, int(runs), None if duration_s is None else float(duration_s), int(seed),
            _estimators(estimators), backend, precision, _settings(set), tmp.name, bool(progress),
        )
    except BaseException:
        tmp.cleanup()
        raise
    return Result(out, tmp, int(seed))


def sweep(
    scenario: Scenario = "thesis-case1",
    params: Optional[Mapping[str, Any]] = None,
    runs: int = 20,
    duration_s: Optional[float] = None,
    seed: int = 1,
    estimators: Union[None, str, Sequence[str]] = None,
    estimator: str = "smo",
    backend: str = "auto",
    precision: str = "f32",
    set: Optional[Mapping[str, Any]] = None,
    progress: bool = True,
) -> SweepResult:
    """Sweep parameters as ``attmc sweep`` does: ``params`` maps a field path to its values
    (a list, or a string in ``--param`` syntax: ``"1e-3:1e-1:5"``, ``"log:1e-5:1:6"``), every
    combination ``runs`` runs; points are ranked for ``estimator``. A sweep of the SMO's
    gains alone runs the SMO alone unless ``estimators`` says otherwise. Other arguments as
    :func:`run`."""
    if not params:
        raise ValueError("params: give at least one field to sweep")
    specs = []
    for path, values in params.items():
        if isinstance(values, str):
            specs.append(f"{path}={values}")
        else:
            specs.append(f"{path}=" + ",".join(repr(float(v)) for v in values))
    text, is_json = _source(scenario)
    tmp = tempfile.TemporaryDirectory(prefix="attmc-sweep-")
    try:
        out = _attmc.sweep(
            text, is_json, specs, int(runs), None if duration_s is None else float(duration_s), int(seed),
            _estimators(estimators), estimator, backend, precision, _settings(set), tmp.name, bool(progress),
        )
    except BaseException:
        tmp.cleanup()
        raise
    return SweepResult(out, tmp)
