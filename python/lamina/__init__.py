"""Lamina: thin flexible plates in multibody systems (ANCF), from Python.

The package calls Lamina's own scenario parser, checks, solvers and output
code, the same as the ``lamina`` command; results come from the run in
memory as numpy arrays. Units are SI throughout (m, s, kg, N, Pa, J).

>>> import lamina
>>> sc = lamina.Scenario.load("examples/b1.toml")
>>> sc["analysis.t_end"] = 0.05
>>> res = lamina.run(sc, elements=(8, 8))
>>> res.sensors["corner"][-1]      # t, x, y, z of the last output step
"""

from __future__ import annotations

import itertools
import json
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _lamina
from ._lamina import Scenario, ScenarioError

__version__ = _lamina.__version__
__all__ = ["Scenario", "ScenarioError", "Result", "Simulation", "run", "sweep", "__version__"]

ScenarioLike = Union[Scenario, str, "os.PathLike[str]", Mapping[str, Any]]


def _scenario(scenario: ScenarioLike) -> Scenario:
    """A checked :class:`Scenario` from a scenario, a file name or a dictionary."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, Mapping):
        return Scenario.from_dict(dict(scenario))
    if isinstance(scenario, (str, os.PathLike)):
        return Scenario.load(os.fspath(scenario))
    raise TypeError(f"expected a Scenario, a file name or a dict, got {type(scenario).__name__}")


class Result:
    """The results of one run, as plain data (it pickles).

    Attributes:
        status: ``"ok"``, ``"interrupted"``, ``"paused"`` (a :class:`Simulation`
            before ``t_end``) or ``"error: ..."`` (a failed run raises nothing;
            its status says why).
        summary: dict, the same as ``summary.json``.
        sensors: dict of name to numpy ``(k, 4)``: t [s], x, y, z [m].
        energy: dict of numpy arrays: ``t``, ``kinetic``, ``elastic``,
            ``potential``, ``total``, ``dissipated`` (and ``driver_work`` with
            drives) [J].
        frequencies_hz: numpy array of a modal run's frequencies [Hz], else None.
        load_steps: list of dicts of a static run (factor, iterations,
            sensors), else None.
        bodies: dict of body name to numpy ``(k, 11)`` as ``bodies.csv``
            (t, x, y, z, qw, qx, qy, qz, wx, wy, wz).
        joints: dict of joint name to a dict of numpy arrays as ``joints.csv``
            (``t``, ``fx`` ... ``mz``, and ``angle``, ``rate``, ``spring``,
            ``drive_torque`` where they apply).
    """

    def __init__(self, parts: Mapping[str, Any]):
        self.status: str = parts["status"]
        self.summary: Dict[str, Any] = json.loads(parts["summary"])
        columns, table = parts["sensors"]
        self.sensors: Dict[str, np.ndarray] = {}
        for i, c in enumerate(columns):
            if c.endswith(".x"):
                self.sensors[c[:-2]] = table[:, [0, i, i + 1, i + 2]].copy()
        columns, table = parts["energy"]
        self.energy: Dict[str, np.ndarray] = {c: table[:, i].copy() for i, c in enumerate(columns)}
        freqs = self.summary.get("frequencies_hz")
        self.frequencies_hz: Optional[np.ndarray] = None if freqs is None else np.asarray(freqs, dtype=float)
        self.load_steps: Optional[List[Dict[str, Any]]] = self.summary.get("load_steps")
        self.bodies: Dict[str, np.ndarray] = {}
        if "bodies" in parts:
            columns, table = parts["bodies"]
            for i, c in enumerate(columns):
                if c.endswith(".x"):
                    self.bodies[c[:-2]] = table[:, [0] + list(range(i, i + 10))].copy()
        self.joints: Dict[str, Dict[str, np.ndarray]] = {}
        if "joints" in parts:
            columns, table = parts["joints"]
            for i, c in enumerate(columns[1:], start=1):
                name, _, key = c.rpartition(".")
                self.joints.setdefault(name, {"t": table[:, 0].copy()})[key] = table[:, i].copy()

    def __repr__(self) -> str:
        return f"Result(status={self.status!r}, analysis={self.summary.get('analysis')!r}, sensors={list(self.sensors)})"


def run(
    scenario: ScenarioLike,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    t_end: Optional[float] = None,
    dt: Optional[float] = None,
    formulation: Optional[str] = None,
    elements: Optional[Tuple[int, int]] = None,
    integrator: Optional[str] = None,
    threads: Optional[int] = None,
) -> Result:
    """Run a scenario whole and return its :class:`Result`.

    ``scenario`` is a :class:`Scenario`, a file name or a dict. ``out`` names
    the directory for the files ``lamina run`` writes (``None``: nothing is
    written to disk). The keywords override the scenario like the command's
    options (``t_end`` and ``dt`` [s], ``elements`` as ``(nx, ny)``).
    ``threads`` sets the worker threads (default: one per core); the results
    have the same bits for any number. The GIL is released while Lamina
    computes; Ctrl-C raises ``KeyboardInterrupt`` after the current step.
    Bad input raises :class:`ScenarioError`; a failed run raises nothing, its
    ``status`` says why.
    """
    sc = _scenario(scenario)
    parts = _lamina._run(
        sc,
        out=None if out is None else os.fspath(out),
        t_end=t_end,
        dt=dt,
        formulation=formulation,
        elements=None if elements is None else (int(elements[0]), int(elements[1])),
        integrator=integrator,
        threads=threads,
    )
    return Result(parts)


class Simulation:
    """A dynamic run under the caller's control.

    >>> sim = lamina.Simulation(sc)
    >>> sim.advance_to(0.05)          # to t = 0.05 s exactly
    >>> sim.position([0.3, 0.3])      # numpy (3,)

    Each advance goes on from where the last one stopped, taking the steps of
    the whole run to ``analysis.t_end`` (a target between two steps shortens
    the step across it); pieces that end at output times give the bits of one
    run. ``out`` names a directory for the files (``None``: none).
    """

    def __init__(self, scenario: ScenarioLike, out: Optional[Union[str, "os.PathLike[str]"]] = None, threads: Optional[int] = None):
        self._sim = _lamina._Simulation(_scenario(scenario), None if out is None else os.fspath(out), threads)

    def advance_to(self, t: float) -> None:
        """Integrate to time ``t`` [s] (at most ``analysis.t_end``).

        Ctrl-C raises ``KeyboardInterrupt`` after the current step; the
        simulation keeps its state there. A diverged run raises RuntimeError.
        """
        self._sim.advance_to(float(t))

    @property
    def t(self) -> float:
        """Time reached [s]."""
        return self._sim.t

    @property
    def t_end(self) -> float:
        """The scenario's end time [s]."""
        return self._sim.t_end

    @property
    def steps(self) -> int:
        """Time steps taken."""
        return self._sim.steps

    @property
    def coordinates(self) -> np.ndarray:
        """Every plate coordinate now, 12 per node (r, r_x, r_y, r_z) [m] (a copy;
        with several plates, theirs side by side in file order)."""
        return self._sim.coordinates

    @property
    def velocities(self) -> np.ndarray:
        """The coordinates' velocities now (a copy)."""
        return self._sim.velocities

    def nodes(self) -> np.ndarray:
        """Nodal positions now, numpy ``(nodes, 3)`` [m]."""
        return self._sim.nodes()

    def position(self, point: Sequence[float], plate: Optional[str] = None) -> np.ndarray:
        """Position now of material point ``point = (X, Y)`` [m] of the plate
        named ``plate`` (needed with several plates), numpy ``(3,)``."""
        return self._sim.position(float(point[0]), float(point[1]), plate)

    def energies(self) -> Dict[str, float]:
        """Energies at the last output step [J]."""
        return self._sim.energies()

    def set_point_force(self, point: Sequence[float], force: Sequence[float], plate: Optional[str] = None) -> None:
        """Replace the point force at material point ``point`` [m] by ``force``
        [N, global axes] (or add one there), from the next advance on."""
        self._sim.set_point_force(float(point[0]), float(point[1]), [float(f) for f in force], plate)

    def result(self) -> Result:
        """The :class:`Result` so far."""
        return Result(self._sim.result())

    def __repr__(self) -> str:
        return f"Simulation(t={self.t}, steps={self.steps}, t_end={self.t_end})"


def _run_one(scenario: Scenario, values: Mapping[str, Any], out: Optional[str], threads: Optional[int]) -> Result:
    """One run of a sweep (a module-level function, so that it pickles)."""
    sc = _with(scenario, values)
    return run(sc, out=out, threads=threads)


def _with(scenario: Scenario, values: Mapping[str, Any]) -> Scenario:
    sc = scenario.__copy__()
    for key, value in values.items():
        sc[key] = value
    return sc


def sweep(
    scenario: ScenarioLike,
    values: Mapping[str, Iterable[Any]],
    executor: Any = None,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    threads: Optional[int] = 1,
) -> List[Result]:
    """Run every combination of ``values`` (dotted key to a list of values).

    Returns a list of :class:`Result`, one per combination in
    ``itertools.product`` order (the last key varies fastest). ``executor``
    is any ``concurrent.futures.Executor`` (a ``ProcessPoolExecutor``, a Dask
    client's ``get_executor()``); ``None`` runs them one after another. The
    results have the same bits whatever runs them. Nothing is written unless
    ``out`` names a directory (one subdirectory per run, by index). Each run
    uses ``threads`` worker threads (default 1, so that parallel workers do
    not oversubscribe the cores). Every combination is checked before any
    runs (:class:`ScenarioError`).
    """
    sc = _scenario(scenario)
    keys = list(values)
    combos = [dict(zip(keys, combo)) for combo in itertools.product(*(list(values[k]) for k in keys))]
    for combo in combos:
        _with(sc, combo)
    dirs = [None if out is None else os.path.join(os.fspath(out), str(i)) for i in range(len(combos))]
    if executor is None:
        return [_run_one(sc, combo, d, threads) for combo, d in zip(combos, dirs)]
    futures = [executor.submit(_run_one, sc, combo, d, threads) for combo, d in zip(combos, dirs)]
    return [f.result() for f in futures]
