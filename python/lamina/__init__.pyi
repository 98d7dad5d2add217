"""Type stubs of the Python package `lamina` (PYTHON.md)."""

import os
from concurrent.futures import Executor
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

__version__: str

class ScenarioError(Exception):
    """A scenario that cannot be run: `file:line: key: message` (`key: message` for a dict)."""

class Scenario:
    """A checked scenario: a file's text, dotted-key settings and the files it refers to."""
    @staticmethod
    def load(path: Union[str, os.PathLike[str]]) -> Scenario: ...
    @staticmethod
    def from_toml(text: str, file: Optional[str] = None) -> Scenario: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Scenario: ...
    def __setitem__(self, key: str, value: Any) -> None: ...
    def __getitem__(self, key: str) -> Any: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def to_toml(self) -> str: ...
    @property
    def file(self) -> str: ...
    @property
    def analysis(self) -> str: ...

ScenarioLike = Union[Scenario, str, os.PathLike[str], Mapping[str, Any]]

class Result:
    """The results of one run, as plain data (it pickles)."""
    status: str
    summary: Dict[str, Any]
    sensors: Dict[str, np.ndarray]
    energy: Dict[str, np.ndarray]
    frequencies_hz: Optional[np.ndarray]
    load_steps: Optional[List[Dict[str, Any]]]
    bodies: Dict[str, np.ndarray]
    joints: Dict[str, Dict[str, np.ndarray]]

def run(
    scenario: ScenarioLike,
    out: Optional[Union[str, os.PathLike[str]]] = None,
    *,
    t_end: Optional[float] = None,
    dt: Optional[float] = None,
    formulation: Optional[str] = None,
    elements: Optional[Tuple[int, int]] = None,
    integrator: Optional[str] = None,
    threads: Optional[int] = None,
) -> Result: ...

class Simulation:
    """A dynamic run under the caller's control."""
    def __init__(
        self, scenario: ScenarioLike, out: Optional[Union[str, os.PathLike[str]]] = None, threads: Optional[int] = None
    ) -> None: ...
    def advance_to(self, t: float) -> None: ...
    @property
    def t(self) -> float: ...
    @property
    def t_end(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def coordinates(self) -> np.ndarray: ...
    @property
    def velocities(self) -> np.ndarray: ...
    def nodes(self) -> np.ndarray: ...
    def position(self, point: Sequence[float], plate: Optional[str] = None) -> np.ndarray: ...
    def energies(self) -> Dict[str, float]: ...
    def set_point_force(self, point: Sequence[float], force: Sequence[float], plate: Optional[str] = None) -> None: ...
    def result(self) -> Result: ...

def sweep(
    scenario: ScenarioLike,
    values: Mapping[str, Iterable[Any]],
    executor: Optional[Executor] = None,
    out: Optional[Union[str, os.PathLike[str]]] = None,
    threads: Optional[int] = 1,
) -> List[Result]: ...
