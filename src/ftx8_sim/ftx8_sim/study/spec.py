"""The study file: what to vary, how to sample it, which runs to make; strict validation.

A study file (YAML) is, at least (every key of this form is kept; the others are optional)::

    samples: 16
    sampling: random          # grid | random | lhs
    seed: 7                   # seed of the sampler (numpy default_rng)
    cases: [yb]
    controllers: [fa, aa]
    t_end: 12.0
    parameters:
      alpha: {min: 0.5, max: 2.0}                       # a scenario key
      "vehicle.yaml:/**.vehicle.mass": {min: 0.8, max: 1.2, plant_only: true}   # a config key

Optional top-level keys: ``seeds`` (sensor-noise seeds per point: a count n, meaning seeds 1..n, or a
list of integers; each point runs once per seed, ``sim.yaml: sensor.seed``), ``fixed`` (config keys
set to one value in every run, e.g. ``"sim.yaml:ftx8_sim.sensor.enabled": true``), ``config_dir``
(the nominal config directory, relative to the study file; default the repository's ``config/``),
``flags`` (``diverge_m``: position error from the reference beyond which a run counts as diverged,
default 0.5 m; ``tilt_rad``: roll/pitch beyond which it does, default 1.0 rad), ``maps``
(``pairs: [[p, q], ...]`` parameter pairs to map, default all pairs; ``bins``, default 8), ``title``.

A parameter is one of

* a **scenario key** (a numeric field of ``ScenarioParams``: ``alpha``, ``T_approach``, ``psi0``,
  ``T_arr``, ``dt``), given to the scenario of every run;
* a **config key** in ``scripts/sweep.py``'s form ``<file>:<node>.<section>[.<sub>].<name>[<i>]``
  (:mod:`ftx8_interfaces_py.config.edit`), written into a copy of the config directory;
  ``plant_only: true`` gives it to the plant only (plant-model error: the controllers keep the
  nominal file; only the scenario's vehicle and sim files qualify), as ``sweep.py --plant-only``;
* a **named group**: any other name with ``keys: {KEY: unit, ...}``; the sampled value v sets every
  key to ``v * unit`` (e.g. one sensor-noise level for all the noise standard deviations).

Its distribution: ``{min, max}`` (uniform; ``log: true`` log-uniform, and log-spaced on a grid) or
``values: [...]`` (a discrete set); on a grid ``n: N`` points between min and max (default:
``samples`` ** (1 / number of parameters), which must then be a whole number). ``scale: true``
makes the sampled number a factor on the nominal value (mass error 0.8..1.3 = -20 %..+30 %).
``name:`` sets the table column (default: the key's last component); ``map: false`` leaves a
parameter off the maps and the summary (a noise seed). A config key whose nominal
value is an integer gets integer values (rounded).

Every error is a :class:`~ftx8_interfaces_py.config.ConfigError` naming the file, the key, the value
and what was expected; both ends of every range are loaded strictly before anything runs.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tempfile
from pathlib import Path
from typing import Any, Mapping

from ftx8_interfaces_py.config import ConfigError, load_yaml
from ftx8_interfaces_py.config.edit import parse_key
from ftx8_sim.scenario import CASES, CONFIG_DIR, load_scenario

from . import configs

__all__ = ["Parameter", "Study", "load_study", "study_from_dict", "SCENARIO_KEYS", "SAMPLINGS"]

SAMPLINGS = ("grid", "random", "lhs")
#: scenario fields a study may vary (numeric scalars the run does not set itself)
SCENARIO_KEYS = ("alpha", "T_approach", "T_arr", "psi0", "dt")
_TOP = {"samples", "sampling", "seed", "seeds", "cases", "controllers", "t_end", "parameters", "fixed",
        "config_dir", "flags", "maps", "title"}
_PARAM = {"min", "max", "values", "n", "log", "scale", "plant_only", "keys", "name", "nominal", "map"}
_FLAGS = {"diverge_m": 0.5, "tilt_rad": 1.0}


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One varied quantity. ``kind``: scenario | key | group. ``targets``: (key, unit) pairs a config
    parameter writes (a key parameter: one pair with unit 1); ``nominal``: the value at the paper's
    operating point (the config's, or 1 with ``scale``), None if there is none."""

    label: str                      # as written in the study file
    name: str                       # table column
    kind: str
    targets: tuple[tuple[str, float], ...] = ()
    lo: float | None = None
    hi: float | None = None
    values: tuple | None = None
    n: int | None = None
    log: bool = False
    scale: bool = False
    plant_only: bool = False
    integer: bool = False
    nominal: Any = None
    base: tuple = ()                # nominal config values of the targets (for scale)
    mapped: bool = True             # on the maps and in the summary (false: e.g. a noise seed)

    def assignments(self, v) -> dict[str, Any]:
        """Config key -> value written for sampled value ``v`` (empty for a scenario key)."""
        out = {}
        for (key, unit), b in zip(self.targets, self.base or (None,) * len(self.targets)):
            x = v if unit == 1 else v * unit
            if isinstance(x, tuple):
                x = list(x)
            if self.scale:
                x = b * x
            if self.integer:
                x = int(round(x))
            elif isinstance(x, int) and not isinstance(x, bool) and isinstance(b, float):
                x = float(x)
            out[key] = x
        return out


@dataclasses.dataclass(frozen=True)
class Study:
    path: str
    samples: int
    sampling: str
    seed: int
    cases: tuple[str, ...]
    controllers: tuple[str, ...]
    t_end: float | None
    parameters: tuple[Parameter, ...]
    seeds: tuple[int, ...] | None = None
    fixed: tuple[tuple[str, Any], ...] = ()
    config_dir: str = ""
    flags: tuple[tuple[str, float], ...] = tuple(_FLAGS.items())
    pairs: tuple[tuple[str, str], ...] = ()
    bins: int = 8
    title: str = ""
    seed_key: str | None = None

    def param(self, name: str) -> Parameter:
        return next(p for p in self.parameters if p.name == name)

    @property
    def digest(self) -> str:
        """Hash of everything that decides the runs (a results directory belongs to one study)."""
        d = dataclasses.asdict(self)
        d.pop("path")
        d.pop("pairs")
        d.pop("bins")
        d.pop("title")
        d["files"] = sorted(configs.snapshot(self.config_dir).items())
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=repr).encode()).hexdigest()[:20]


def _err(path, where: str, value, why: str) -> ConfigError:
    return ConfigError(f"{path}: {where} = {value!r}: {why}")


def load_study(path, config_dir=None) -> Study:
    """Read and validate a study file (ConfigError naming file, key, value)."""
    path = Path(path)
    doc = load_yaml(path)
    return study_from_dict(doc, path, config_dir=config_dir)


def _plant_files(cases, config_dir, path) -> set[str]:
    files = set()
    for c in cases:
        sc = load_scenario(c, config_dir=config_dir)
        files |= {sc.vehicle_file, sc.sim_file}
    return files


def _parse_param(label: str, spec, path, config_dir, plant_files, sampling) -> Parameter:
    where = f"parameters.{label}"
    if not isinstance(spec, Mapping):
        raise _err(path, where, spec, "expected a mapping like {min: 0.5, max: 2.0} or {values: [...]}")
    unknown = sorted(set(spec) - _PARAM)
    if unknown:
        raise _err(path, f"{where}.{unknown[0]}", spec[unknown[0]], f"unknown key; expected one of {sorted(_PARAM)}")
    for b in ("log", "scale", "plant_only", "map"):
        if b in spec and not isinstance(spec[b], bool):
            raise _err(path, f"{where}.{b}", spec[b], "expected true or false")
    if ":" in label:
        kind = "key"
        try:
            k = parse_key(label)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {where}: unknown parameter: {exc}") from None
        if "keys" in spec:
            raise _err(path, f"{where}.keys", spec["keys"], "a config key parameter sets itself; keys: is for named groups")
        targets = ((label, 1),)
    elif "keys" in spec:
        kind = "group"
        keys = spec["keys"]
        if not isinstance(keys, Mapping) or not keys:
            raise _err(path, f"{where}.keys", keys, "expected a mapping {KEY: unit, ...}")
        targets = []
        for key, unit in keys.items():
            try:
                parse_key(key)
            except ConfigError as exc:
                raise ConfigError(f"{path}: {where}.keys: {exc}") from None
            if not _num(unit):
                raise _err(path, f"{where}.keys.{key}", unit, "expected a finite number (the value per unit)")
            targets.append((key, unit))
        targets = tuple(targets)
    elif label in SCENARIO_KEYS:
        kind = "scenario"
        targets = ()
    else:
        raise _err(path, "parameters", label,
                   f"unknown parameter: expected a scenario key {list(SCENARIO_KEYS)}, a config key "
                   f"'<file>.yaml:<node>.<section>.<name>' or a named group with keys:")
    plant_only = bool(spec.get("plant_only", False))
    if plant_only:
        if kind == "scenario":
            raise _err(path, f"{where}.plant_only", True, "a scenario key reaches plant and controllers alike")
        for key, _ in targets:
            f = parse_key(key).file
            if f not in plant_files:
                raise _err(path, f"{where}.plant_only", True,
                           f"plant-only keys must be in the plant's files {sorted(plant_files)}, not {f}")
    base = []
    integer = False
    for key, _ in targets:
        try:
            b = configs.nominal_value(config_dir, key)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {where}: unknown parameter: {exc}") from None
        if isinstance(b, bool) or isinstance(b, (list, dict, str)):
            if "values" not in spec or kind != "key":
                raise _err(path, where, b, f"{key} is not a number ({type(b).__name__}): give values: [...]")
        integer = integer or (isinstance(b, int) and not isinstance(b, bool))
        base.append(b)
    scale = bool(spec.get("scale", False))
    if scale and not all(_num(b) for b in base):
        raise _err(path, f"{where}.scale", True, "scale needs numeric nominal values")
    if scale and kind == "scenario":
        raise _err(path, f"{where}.scale", True, "scale is for config keys")
    log = bool(spec.get("log", False))
    values = spec.get("values")
    lo, hi, n = spec.get("min"), spec.get("max"), spec.get("n")
    if values is not None:
        if "min" in spec or "max" in spec:
            raise _err(path, f"{where}.values", values, "give either values or min/max, not both")
        if not isinstance(values, list) or not values:
            raise _err(path, f"{where}.values", values, "expected a non-empty list")
        for v in values:
            if isinstance(v, float) and not math.isfinite(v):
                raise _err(path, f"{where}.values", v, "must be finite")
        values = tuple(tuple(v) if isinstance(v, list) else v for v in values)
    else:
        if lo is None or hi is None:
            raise _err(path, where, dict(spec), "expected min and max (or values)")
        for nm, v in (("min", lo), ("max", hi)):
            if not _num(v):
                raise _err(path, f"{where}.{nm}", v, "expected a finite number")
        if not lo < hi:
            raise _err(path, f"{where}.min", lo, f"bad range: must be < max = {hi!r}")
        if log and lo <= 0:
            raise _err(path, f"{where}.min", lo, "bad range: log needs min > 0")
        lo, hi = float(lo), float(hi)
    if n is not None:
        if sampling != "grid":
            raise _err(path, f"{where}.n", n, f"n is for grid sampling (this study: {sampling})")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1 or values is not None:
            raise _err(path, f"{where}.n", n, "expected an integer >= 1 with min/max")
    # nominal: the operating point of the paper (marked on the maps)
    if "nominal" in spec:
        nominal = spec["nominal"]
    elif kind == "scenario":
        noms = {getattr(load_scenario(c, config_dir=config_dir), label) for c in ("yb",)}
        nominal = noms.pop()
    elif scale:
        nominal = 1.0
    elif kind == "key":
        nominal = base[0]
    else:  # a group: the v at which every key has its nominal value, if there is one
        ratios = {(b / u if _num(b) else None) for (_, u), b in zip(targets, base)}
        nominal = ratios.pop() if len(ratios) == 1 else None
    name = spec.get("name")
    if name is None:
        if kind == "key":
            k = parse_key(label)
            name = k.path[-1] + ("" if k.index is None else f"[{k.index}]")
        else:
            name = label
    if not isinstance(name, str) or not name:
        raise _err(path, f"{where}.name", name, "expected a non-empty string")
    p = Parameter(label=label, name=name, kind=kind, targets=targets, lo=lo, hi=hi, values=values, n=n,
                  log=log, scale=scale, plant_only=plant_only, integer=integer, nominal=nominal, base=tuple(base),
                  mapped=bool(spec.get("map", True)))
    _check_ends(p, path, where, config_dir)
    return p


def _check_ends(p: Parameter, path, where, config_dir) -> None:
    """Both ends of the range (every value of a set) through the strict loaders."""
    ends = p.values if p.values is not None else (p.lo, p.hi)
    if p.kind == "scenario":
        for v in ends:
            for c in CASES:
                try:
                    load_scenario(c, config_dir=config_dir, **{p.label: v})
                except (ConfigError, TypeError) as exc:
                    raise ConfigError(f"{path}: {where} = {v!r}: bad range: {exc}") from None
        return
    with tempfile.TemporaryDirectory(prefix="ftx8-study-check-") as tmp:
        for i, v in enumerate(ends):
            try:
                configs.override_validated(config_dir, Path(tmp) / f"v{i}", p.assignments(v))
            except ConfigError as exc:
                raise ConfigError(f"{path}: {where} = {v!r}: bad range: {exc}") from None


def study_from_dict(doc: Mapping, path="<study>", config_dir=None) -> Study:
    path = Path(path) if not isinstance(path, Path) else path
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    unknown = sorted(set(doc) - _TOP)
    if unknown:
        raise _err(path, unknown[0], doc[unknown[0]], f"unknown key; expected one of {sorted(_TOP)}")
    if config_dir is None:
        config_dir = doc.get("config_dir")
        if config_dir is not None:
            if not isinstance(config_dir, str):
                raise _err(path, "config_dir", config_dir, "expected a path")
            config_dir = (path.parent / config_dir) if not Path(config_dir).is_absolute() else Path(config_dir)
        else:
            config_dir = CONFIG_DIR
    config_dir = Path(config_dir).resolve()
    if not config_dir.is_dir():
        raise _err(path, "config_dir", str(config_dir), "no such directory")
    sampling = doc.get("sampling", "random")
    if sampling not in SAMPLINGS:
        raise _err(path, "sampling", sampling, f"expected one of {list(SAMPLINGS)}")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(path, "seed", seed, "expected an integer >= 0")
    cases = doc.get("cases", list(CASES))
    if not isinstance(cases, list) or not cases or len(set(cases)) != len(cases):
        raise _err(path, "cases", cases, f"expected a list of distinct cases from {list(CASES)}")
    for c in cases:
        if c not in CASES:
            raise _err(path, "cases", c, f"unknown case; expected one of {list(CASES)}")
    ctrls = doc.get("controllers", ["fa", "aa"])
    if not isinstance(ctrls, list) or not ctrls or len(set(ctrls)) != len(ctrls):
        raise _err(path, "controllers", ctrls, "expected a list of distinct controllers from ['fa', 'aa']")
    for c in ctrls:
        if c not in ("fa", "aa"):
            raise _err(path, "controllers", c, "unknown controller; expected one of ['fa', 'aa']")
    t_end = doc.get("t_end")
    if t_end is not None and not (_num(t_end) and 0 < t_end <= 1000):
        raise _err(path, "t_end", t_end, "expected a number in (0, 1000] s")
    for c in cases:
        load_scenario(c, config_dir=config_dir)  # the nominal files load
    plant_files = _plant_files(cases, config_dir, path)
    params_doc = doc.get("parameters")
    if not isinstance(params_doc, Mapping) or not params_doc:
        raise _err(path, "parameters", params_doc, "expected a mapping of at least one parameter")
    params = tuple(_parse_param(str(lbl), spec, path, config_dir, plant_files, sampling)
                   for lbl, spec in params_doc.items())
    names = [p.name for p in params]
    for p in params:
        if names.count(p.name) > 1:
            raise _err(path, f"parameters.{p.label}.name", p.name, "two parameters share this column name: "
                       "give one a name:")
    written = {}
    for p in params:
        for key, _ in p.targets:
            if key in written:
                raise _err(path, f"parameters.{p.label}", key, f"this key is already set by {written[key]}")
            written[key] = f"parameters.{p.label}"
    samples = doc.get("samples")
    if sampling == "grid":
        free = [p for p in params if p.values is None and p.n is None]
        if free:
            if samples is None:
                raise _err(path, f"parameters.{free[0].label}", "min/max", "a grid needs n: or values: (or samples:)")
            fixed_n = math.prod(len(p.values) if p.values is not None else p.n for p in params if p not in free)
            per = round((samples / fixed_n) ** (1 / len(free))) if samples % fixed_n == 0 else 0
            if per < 1 or per ** len(free) * fixed_n != samples:
                raise _err(path, "samples", samples, f"not a full grid of {len(free)} parameters with min/max "
                           f"(times {fixed_n} fixed points): give n: per parameter")
            params = tuple(dataclasses.replace(p, n=per) if p in free else p for p in params)
        total = math.prod(len(p.values) if p.values is not None else p.n for p in params)
        if samples is not None and samples != total:
            raise _err(path, "samples", samples, f"the grid has {total} points")
        samples = total
    elif isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise _err(path, "samples", samples, "expected an integer >= 1")
    seeds = doc.get("seeds")
    seed_key = None
    if seeds is not None:
        if isinstance(seeds, int) and not isinstance(seeds, bool) and seeds >= 1:
            seeds = list(range(1, seeds + 1))
        if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and not isinstance(s, bool)
                                                                and s >= 0 for s in seeds):
            raise _err(path, "seeds", seeds, "expected a count >= 1 or a list of integers >= 0")
        sims = {load_scenario(c, config_dir=config_dir).sim_file for c in cases}
        if len(sims) != 1:
            raise _err(path, "seeds", seeds, f"the cases use different sim files {sorted(sims)}")
        seed_key = f"{sims.pop()}:ftx8_sim.sensor.seed"
        if seed_key in written:
            raise _err(path, "seeds", seeds, f"{seed_key} is also a parameter")
        seeds = tuple(seeds)
    fixed = doc.get("fixed", {}) or {}
    if not isinstance(fixed, Mapping):
        raise _err(path, "fixed", fixed, "expected a mapping {KEY: value}")
    for key, v in fixed.items():
        if key in written:
            raise _err(path, f"fixed.{key}", v, f"also set by {written[key]}")
    if fixed:
        with tempfile.TemporaryDirectory(prefix="ftx8-study-check-") as tmp:
            try:
                configs.override_validated(config_dir, Path(tmp) / "fixed", dict(fixed))
            except ConfigError as exc:
                raise ConfigError(f"{path}: fixed: {exc}") from None
    flags = dict(_FLAGS)
    fl = doc.get("flags", {}) or {}
    if not isinstance(fl, Mapping):
        raise _err(path, "flags", fl, f"expected a mapping with keys {sorted(_FLAGS)}")
    for k, v in fl.items():
        if k not in _FLAGS:
            raise _err(path, f"flags.{k}", v, f"unknown key; expected one of {sorted(_FLAGS)}")
        if not (_num(v) and v > 0):
            raise _err(path, f"flags.{k}", v, "expected a number > 0")
        flags[k] = float(v)
    maps = doc.get("maps", {}) or {}
    if not isinstance(maps, Mapping) or set(maps) - {"pairs", "bins"}:
        raise _err(path, "maps", maps, "expected a mapping with pairs: [[p, q], ...] and bins: N")
    numeric = [p.name for p in params if p.mapped and (p.values is None or all(_num(v) for v in p.values))]
    pairs = maps.get("pairs")
    if pairs is None:
        pairs = [(a, b) for i, a in enumerate(numeric) for b in numeric[i + 1:]]
    else:
        if not isinstance(pairs, list):
            raise _err(path, "maps.pairs", pairs, "expected a list of [p, q]")
        for pr in pairs:
            if not (isinstance(pr, list) and len(pr) == 2 and all(x in numeric for x in pr) and pr[0] != pr[1]):
                raise _err(path, "maps.pairs", pr, f"expected [p, q] of two numeric parameters from {numeric}")
    bins = maps.get("bins", 8)
    if isinstance(bins, bool) or not isinstance(bins, int) or not 2 <= bins <= 100:
        raise _err(path, "maps.bins", bins, "expected an integer in [2, 100]")
    title = doc.get("title", "")
    return Study(path=str(path), samples=int(samples), sampling=sampling, seed=seed, cases=tuple(cases),
                 controllers=tuple(ctrls), t_end=None if t_end is None else float(t_end), parameters=params,
                 seeds=seeds, fixed=tuple(fixed.items()), config_dir=str(config_dir),
                 flags=tuple(flags.items()), pairs=tuple(tuple(p) for p in pairs), bins=bins, title=str(title),
                 seed_key=seed_key)
