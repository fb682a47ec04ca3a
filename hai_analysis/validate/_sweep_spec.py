"""The sweep specification: a TOML file of data (never code) and its checks.

A sweep runs one built-in model over missions x a grid of minimum
inter-sample times (per sampler, by the sampler names of
:attr:`ClosedLoop.samplers <hai_analysis.loop.ClosedLoop.samplers>`) x a
seeded population of commanders.  The file is read
with :mod:`tomllib` and every key is checked; an error names the bad key and
says how to fix it.  See ``docs/sweeps.md`` for the format.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .._errors import ParameterError
from .._input import MAX_HORIZON, load_toml
from ..loop import SAMPLERS

__all__ = ["SweepSpec", "Distribution", "SweepSpecError", "DISTRIBUTIONS", "DEFAULT_CHUNK_SIZE", "TAU_KEYS",
           "MAX_RUNS"]

#: Most runs in one spec (missions x tau grid x commanders), checked before any grid is built.
MAX_RUNS = 10 ** 6
#: Commanders per task: one task simulates one mission for this many commanders at every tau.
DEFAULT_CHUNK_SIZE = 10
#: Distribution kinds and their required (and optional) keys.
DISTRIBUTIONS: Mapping[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "fixed": (("value",), ()),
    "uniform": (("lo", "hi"), ()),
    "normal": (("mean", "sd"), ("lo", "hi")),
    "lognormal": (("mu", "sigma"), ("lo", "hi")),
}
_TOP_KEYS = ("model", "sweep", "commanders", "simulation")
_MODEL_KEYS = ("name", "settings")
#: ``[sweep]`` keys of the per-sampler grids, in sampler order: ``tau_plant``, ``tau_commander``.
TAU_KEYS = tuple(f"tau_{name}" for name in SAMPLERS)
_SWEEP_KEYS = ("missions", "tau") + TAU_KEYS + ("horizon", "chunk_size")
_COMMANDER_KEYS = ("n", "seed", "kappa")
#: Without a ``[commanders]`` table: one commander with the model's parameters.
_DEFAULT_COMMANDERS = {"n": 1, "seed": 0}
_GRID_KEYS = ("start", "stop", "num", "spacing")
_SPACINGS = ("linear", "log")


class SweepSpecError(ParameterError):
    """A sweep specification is malformed; the message names the key and the fix."""


def _fail(where: str, problem: str, fix: str) -> SweepSpecError:
    return SweepSpecError(f"[{where}] {problem.rstrip('.')}. Fix: {fix}")


def _check_keys(table: Any, allowed: tuple[str, ...], where: str) -> dict:
    if not isinstance(table, dict):
        raise _fail(where, f"must be a table, got {type(table).__name__}", f"write it as [{where}] with keys")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise _fail(where, f"unknown key(s) {', '.join(map(repr, unknown))}",
                    f"use only {', '.join(allowed)}")
    return table


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(where, f"must be a finite number, got {value!r}", "write a number such as 0.5")
    return float(value)


@dataclass(frozen=True)
class Distribution:
    """Distribution of one commander parameter (``kappa``) over the population.

    Parameters
    ----------
    kind : {"fixed", "uniform", "normal", "lognormal"}
        ``fixed(value)``; ``uniform(lo, hi)``; ``normal(mean, sd)`` and
        ``lognormal(mu, sigma)`` (``mu``, ``sigma`` of ``log X``), both clipped
        (:func:`numpy.clip`, so mass collects at the bounds) to the optional
        ``[lo, hi]``.
    args : mapping of str to float
        The keys of :data:`DISTRIBUTIONS` for ``kind``.
    """

    kind: str
    args: Mapping[str, float]

    @classmethod
    def from_table(cls, table: Any, where: str) -> "Distribution":
        """Parse ``{dist = "normal", mean = 1.5, sd = 0.1, lo = 1, hi = 2}``."""
        if not isinstance(table, dict) or "dist" not in table:
            raise _fail(where, "must be a table with a 'dist' key",
                        f'write e.g. {where} = {{ dist = "uniform", lo = 0.2, hi = 1.0 }}')
        kind = table["dist"]
        if kind not in DISTRIBUTIONS:
            raise _fail(f"{where}.dist", f"unknown distribution {kind!r}", f"use one of {', '.join(DISTRIBUTIONS)}")
        required, optional = DISTRIBUTIONS[kind]
        _check_keys(table, ("dist",) + required + optional, where)
        missing = [k for k in required if k not in table]
        if missing:
            raise _fail(where, f"{kind} needs {', '.join(missing)}", f"add {', '.join(k + ' = ...' for k in missing)}")
        args = {k: _number(table[k], f"{where}.{k}") for k in required + optional if k in table}
        lo, hi = args.get("lo", -math.inf), args.get("hi", math.inf)
        if lo > hi or (kind == "uniform" and lo >= hi):
            raise _fail(where, f"lo = {lo:g} must be below hi = {hi:g}", "swap or widen the bounds")
        for scale in ("sd", "sigma"):
            if scale in args and args[scale] < 0:
                raise _fail(f"{where}.{scale}", f"must be >= 0, got {args[scale]:g}", "give a non-negative spread")
        return cls(kind, args)

    def draw(self, rng: np.random.Generator) -> float:
        """One value from ``rng`` (clipped to ``[lo, hi]`` for the normal kinds)."""
        a = self.args
        if self.kind == "fixed":
            return a["value"]
        if self.kind == "uniform":
            return float(rng.uniform(a["lo"], a["hi"]))
        raw = rng.normal(a["mean"], a["sd"]) if self.kind == "normal" else rng.lognormal(a["mu"], a["sigma"])
        return float(np.clip(raw, a.get("lo", -math.inf), a.get("hi", math.inf)))


def _grid(value: Any, where: str) -> tuple[float, ...]:
    """A list of numbers, or ``{start, stop, num, spacing = "linear"|"log"}``."""
    if isinstance(value, dict):
        _check_keys(value, _GRID_KEYS, where)
        missing = [k for k in ("start", "stop", "num") if k not in value]
        if missing:
            raise _fail(where, f"a grid table needs {', '.join(missing)}", "write { start = 0.1, stop = 2.0, num = 20 }")
        num = value["num"]
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_RUNS:
            raise _fail(f"{where}.num", f"must be an integer in [1, {MAX_RUNS}] (the most runs in one spec), "
                        f"got {num!r}", "write num = 20, or split the study into several specs")
        spacing = value.get("spacing", "linear")
        if spacing not in _SPACINGS:
            raise _fail(f"{where}.spacing", f"unknown spacing {spacing!r}", f"use one of {', '.join(_SPACINGS)}")
        start, stop = _number(value["start"], f"{where}.start"), _number(value["stop"], f"{where}.stop")
        if spacing == "log" and min(start, stop) <= 0:
            raise _fail(where, "a log grid needs start, stop > 0", "use positive bounds or spacing = \"linear\"")
        values = np.geomspace(start, stop, num) if spacing == "log" else np.linspace(start, stop, num)
    elif isinstance(value, list):
        values = [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]
    else:
        raise _fail(where, f"must be a list of numbers or a grid table, got {type(value).__name__}",
                    "write tau = [0.1, 1.0] or tau = { start = 0.1, stop = 2.0, num = 20 }")
    values = tuple(sorted({float(v) for v in values}))
    if not values:
        raise _fail(where, "the grid is empty", "give at least one value")
    if values[0] <= 0:
        raise _fail(where, f"minimum inter-sample times must be > 0, got {values[0]:g}",
                    "tau > 0 rules out Zeno behaviour; remove zero and negative values")
    return values


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep specification (build with :meth:`from_toml` or :meth:`from_dict`).

    Attributes
    ----------
    model : str
        Built-in model name (:data:`hai_analysis.library.MODELS`) or the path of a model file
        (parsed, never executed; relative to the working directory).
    settings : mapping of str to str
        Overrides of the model's settings or parameters, as for ``--set``.
    missions : tuple of str
        Missions to run (names of the model's missions, exactly).
    tau_pairs : tuple of (float or None, float or None)
        The ``(plant, commander)`` grid (one entry per name of
        :data:`~hai_analysis.loop.SAMPLERS`): ``(tau, tau)`` for ``tau = [...]``
        (every sampler of the model; a one-sampler model ignores the second),
        else the product of ``tau_plant`` and ``tau_commander``, ``None``
        where a sampler has no grid (it keeps the model's value).
    horizon : float
        Simulated time of every run (s).
    n_commanders, seed : int
        Population size and seed (1 and 0 without a ``[commanders]`` table).
    kappa : mapping of str to Distribution
        Distribution of each sampled commander parameter; the others keep
        the model's value.
    chunk_size : int
        Commanders per task.
    simulation : mapping
        Keyword arguments of :class:`~hai_analysis.simulate.SimulationSettings`.
    """

    model: str
    settings: Mapping[str, str]
    missions: tuple[str, ...]
    tau_pairs: tuple[tuple[float | None, ...], ...]
    horizon: float
    n_commanders: int
    seed: int
    kappa: Mapping[str, Distribution]
    chunk_size: int = DEFAULT_CHUNK_SIZE
    simulation: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_toml(cls, path: str | Path) -> "SweepSpec":
        """Read and check a TOML sweep file.

        Parameters
        ----------
        path : path
            The ``.toml`` file.

        Returns
        -------
        SweepSpec

        Raises
        ------
        SweepSpecError
            Unreadable TOML (or too large or deep, :mod:`hai_analysis._input`),
            unknown key, wrong type, empty grid, ``tau <= 0``, more than
            :data:`MAX_RUNS` runs, unknown model, mission, setting or commander parameter.

        Examples
        --------
        >>> spec = SweepSpec.from_toml("examples/sweep_example.toml")  # doctest: +SKIP
        >>> spec.n_runs                                                # doctest: +SKIP
        3000
        """
        data = load_toml(path, expected="a sweep spec (TOML, docs/sweeps.md)", error=SweepSpecError)
        try:
            return cls.from_dict(data)
        except SweepSpecError as err:
            raise SweepSpecError(f"{path}: {err}") from None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SweepSpec":
        """Check a spec given as the dict :func:`tomllib.loads` returns (see :meth:`from_toml`)."""
        _check_keys(dict(data), _TOP_KEYS, "spec")
        for key in ("model", "sweep"):
            if key not in data:
                raise _fail(key, "missing table", f"add a [{key}] table (see docs/sweeps.md)")
        model = _check_keys(data["model"], _MODEL_KEYS, "model")
        if not isinstance(model.get("name"), str):
            raise _fail("model.name", "missing or not a string", "write name = ... with a built-in model "
                        "(hai-analysis models lists them)")
        raw = model.get("settings", {})
        raw_settings = _check_keys(raw, tuple(raw) if isinstance(raw, dict) else (), "model.settings")
        settings = {}
        for k, v in raw_settings.items():
            if isinstance(v, (dict, list)) or isinstance(v, bool):
                raise _fail(f"model.settings.{k}", f"must be a number or a string, got {v!r}", "write k_p = 40")
            settings[k] = str(v)
        sweep = _check_keys(data["sweep"], _SWEEP_KEYS, "sweep")
        missions = sweep.get("missions")
        if (not isinstance(missions, list) or not missions or not all(isinstance(m, str) for m in missions)
                or len(set(missions)) != len(missions)):
            raise _fail("sweep.missions", f"must be a non-empty list of distinct names, got {missions!r}",
                        "write missions = [...] with some of the model's missions, each once")
        per_sampler = [k for k in TAU_KEYS if k in sweep]
        if "tau" in sweep and per_sampler:
            raise _fail("sweep", f"give either tau (every sampler) or {' and/or '.join(TAU_KEYS)}, not both",
                        "remove one form")
        if "tau" in sweep:
            grids = [_grid(sweep["tau"], "sweep.tau")]
        elif per_sampler:
            grids = [_grid(sweep[k], f"sweep.{k}") if k in sweep else (None,) for k in TAU_KEYS]
        else:
            raise _fail("sweep", "no tau grid", f"add tau = [...] (every sampler) or {' and/or '.join(TAU_KEYS)}")
        if "horizon" not in sweep:
            raise _fail("sweep.horizon", "missing", "add horizon = 40.0 (seconds)")
        horizon = _number(sweep["horizon"], "sweep.horizon")
        if not 0 < horizon <= MAX_HORIZON:
            raise _fail("sweep.horizon", f"must be in (0, {MAX_HORIZON:g}] s, got {horizon:g}",
                        "give the simulated time in seconds (the cap bounds the work of every run)")
        longest = max(t for g in grids for t in g if t is not None)
        if longest > horizon:
            where = "sweep.tau" if "tau" in sweep else "sweep"
            raise _fail(where, f"tau {longest:g} s is longer than the horizon ({horizon:g} s): no sample would "
                        "happen in those runs", "give taus at most the horizon, or a longer horizon (as simulate "
                        "requires)")
        chunk = sweep.get("chunk_size", DEFAULT_CHUNK_SIZE)
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise _fail("sweep.chunk_size", f"must be an integer >= 1, got {chunk!r}", "write chunk_size = 10")
        com = _check_keys(data.get("commanders", dict(_DEFAULT_COMMANDERS)), _COMMANDER_KEYS, "commanders")
        for key in ("n", "seed"):
            v = com.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if key == "n" else 0):
                if key == "n":
                    raise _fail("commanders.n", f"must be an integer in [1, {MAX_RUNS}] (the most runs in one spec), "
                                f"got {v!r}", "write n = 50")
                raise _fail("commanders.seed", f"must be an integer >= 0, got {v!r}", "write seed = 1")
        n_runs = len(missions) * math.prod(map(len, grids)) * com["n"]       # checked before the grid is built
        if n_runs > MAX_RUNS:
            raise _fail("sweep", f"{len(missions)} missions x {' x '.join(str(len(g)) for g in grids)} tau values x "
                        f"{com['n']} commanders = {n_runs} runs, above the limit of {MAX_RUNS} in one spec",
                        "use fewer commanders or coarser grids, or split the study into several specs")
        pairs = tuple((t,) * len(TAU_KEYS) for t in grids[0]) if "tau" in sweep else tuple(itertools.product(*grids))
        kappa_tab = com.get("kappa", {})
        if not isinstance(kappa_tab, dict):
            raise _fail("commanders.kappa", "must be a table of distributions", "write [commanders.kappa.trust_rate]")
        kappa = {k: Distribution.from_table(v, f"commanders.kappa.{k}") for k, v in sorted(kappa_tab.items())}
        raw = data.get("simulation", {})
        simulation = dict(_check_keys(raw, tuple(raw) if isinstance(raw, dict) else (), "simulation"))
        spec = cls(model["name"], settings, tuple(missions), pairs, horizon, com["n"], com["seed"],
                   kappa, chunk, simulation)
        spec._check_against_model(tuple(per_sampler))
        return spec

    def _check_against_model(self, tau_keys: tuple[str, ...] = ()) -> None:
        """Check names against the model: missions, settings, sampler grids, kappa names, simulation keys."""
        from ..library import MODELS, resolve_model
        from ..simulate import SimulationSettings

        from ..library import is_model_file

        if self.model not in MODELS and not is_model_file(self.model):
            raise _fail("model.name", f"unknown model {self.model!r}",
                        f"use one of {', '.join(MODELS)} or the path of a model file (TOML, docs/model_files.md)")
        try:
            builtin, _, loop, _ = resolve_model(self.model, self.settings)
        except ParameterError as err:
            problem, _, fix = str(err).partition(". Fix: ")
            raise _fail("model.settings", problem, fix.replace("--set ", "") or "remove or rename that setting") from None
        for m in self.missions:
            if m not in builtin.missions:
                raise _fail("sweep.missions", f"unknown mission {m!r}", f"use some of {', '.join(builtin.missions)}")
        for name, key in zip(SAMPLERS, TAU_KEYS):
            if key in tau_keys and name not in loop.samplers:
                raise _fail(f"sweep.{key}", f"{self.model} has no {name} sampler (its samplers: "
                            f"{', '.join(loop.samplers.names)})", f"use tau or tau_{loop.samplers.names[0]}")
        allowed = loop.trust.kappa_names
        for k in self.kappa:
            if k not in allowed:
                raise _fail(f"commanders.kappa.{k}", f"{k!r} is not a commander parameter of {self.model}",
                            f"use some of {', '.join(allowed)}" if allowed else "remove it: the model has none")
        try:
            SimulationSettings(**self.simulation)
        except (TypeError, ParameterError) as err:
            raise _fail("simulation", str(err), "use the fields of hai_analysis.simulate.SimulationSettings") from None

    # ------------------------------------------------------------------ derived
    @property
    def n_runs(self) -> int:
        """Number of runs: missions x tau pairs x commanders."""
        return len(self.missions) * len(self.tau_pairs) * self.n_commanders

    def commander_kappa(self, commander: int) -> dict[str, float]:
        """The sampled parameters of commander ``commander`` (0-based).

        Each value comes from its own generator
        ``default_rng(SeedSequence(seed, spawn_key=(commander, crc32(name))))``,
        so it depends only on the seed, the commander's index and the
        parameter's name and distribution: not on ``n``, on the other
        parameters or on the order in which runs execute.
        """
        out = {}
        for name, dist in self.kappa.items():
            seq = np.random.SeedSequence(self.seed, spawn_key=(int(commander), zlib.crc32(name.encode())))
            out[name] = dist.draw(np.random.default_rng(seq))
        return out

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of the checked spec (what :meth:`digest` hashes)."""
        d = asdict(self)
        d["kappa"] = {k: {"dist": v.kind, **v.args} for k, v in self.kappa.items()}
        d["tau_pairs"] = [list(p) for p in self.tau_pairs]
        return d

    def digest(self) -> str:
        """Hash of the checked spec: part files of a sweep are kept under it."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]
