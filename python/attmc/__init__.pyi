"""Type stubs of the attmc package (units in the argument and column names)."""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import pandas as pd

Scenario = Union[str, os.PathLike, Mapping[str, Any]]

def scenario(name_or_path: Union[str, os.PathLike]) -> Dict[str, Any]: ...
def check(s: Mapping[str, Any]) -> Dict[str, Any]: ...

class Result:
    stats: pd.DataFrame
    runs: pd.DataFrame
    manifest: Dict[str, Any]
    def trace(self, run: int = 0) -> pd.DataFrame: ...
    def save(self, dir: Union[str, os.PathLike]) -> str: ...

class SweepResult:
    points: pd.DataFrame
    best: Dict[str, Optional[int]]
    pareto: List[int]
    def save(self, dir: Union[str, os.PathLike]) -> str: ...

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
) -> Result: ...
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
) -> SweepResult: ...
