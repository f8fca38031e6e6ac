"""Types of the Rust extension `attmc._attmc` (python/src/lib.rs); the public API is in
attmc/__init__.py, which calls these."""

from typing import Any, Dict, List, Optional

GIT_REVISION: str
# `attmc validate`'s f32 tolerance on attitude-error statistics, GPU against the reference.
ATT_REL_F32: float

def scenario_toml(name_or_path: str) -> str: ...
def check_json(json: str) -> str: ...
def run(
    scenario: str,
    json: bool,
    runs: int,
    duration_s: Optional[float],
    seed: int,
    estimators: Optional[str],
    backend: str,
    precision: str,
    set: List[str],
    out_dir: str,
    progress: bool,
) -> Dict[str, Any]: ...
def run_trace(scenario_toml: str, seed: int, run: int, backend: str, precision: str) -> Dict[str, List[Any]]: ...
def sweep(
    scenario: str,
    json: bool,
    params: List[str],
    runs: int,
    duration_s: Optional[float],
    seed: int,
    estimators: Optional[str],
    estimator: str,
    backend: str,
    precision: str,
    set: List[str],
    out_dir: str,
    progress: bool,
) -> Dict[str, Any]: ...
