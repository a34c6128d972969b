"""Config directories for studies: strict validation of a copy, the value a key has, and the
per-run copies a worker writes.

Editing by key is :mod:`ftx8_interfaces_py.config.edit` (one implementation; this module only calls
it). Keys are ``<file>:<node>.<section>[.<sub>...].<name>[<i>]`` (``control.yaml:observer.observer.K_F``,
``vehicle.yaml:/**.vehicle.mass``, ``sim.yaml:ftx8_sim.sensor.noise_p``).

A study ships its nominal config directory to the workers as text (:func:`snapshot`), so a worker on
another machine needs the installed packages but not the study's files; :func:`materialise` writes
it (once per worker process) and :func:`run_dirs` writes the overridden copies of one run.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping, Sequence

from ftx8_interfaces_py.config import edit as config_edit
from ftx8_interfaces_py.config import ConfigError, load_yaml
from ftx8_interfaces_py.config.edit import parse_key
from ftx8_sim import batch
from ftx8_sim.scenario import load_scenario

__all__ = ["validate_config_dir", "override_validated", "effective_values", "file_values", "nominal_value", "snapshot",
           "materialise", "run_dirs"]


def validate_config_dir(config_dir) -> None:
    """Load every scenario of ``config_dir/scenarios`` with its vehicle, sim and control files strictly
    (``ftx8_sim.batch.params_for``: the loaders of the batch runner and the nodes), for the
    scenario's own controller. Raises ConfigError naming file, key and bound."""
    config_dir = Path(config_dir)
    scen = sorted((config_dir / "scenarios").glob("*.yaml"))
    if not scen:
        raise ConfigError(f"{config_dir}: no scenarios/*.yaml: not a config directory")
    for path in scen:
        sc = load_scenario(str(path))
        batch.params_for(sc, sc.controller, config_dir)


def override_validated(config_dir_src, out_dir, overrides: Mapping[str, Any]) -> Path:
    """``config_edit.override_config`` with the copy then loaded strictly (:func:`validate_config_dir`)."""
    return config_edit.override_config(config_dir_src, out_dir, overrides, validate=validate_config_dir)


def _lookup(obj, names: Sequence[str]):
    for n in names:
        if not dataclasses.is_dataclass(obj) or not hasattr(obj, n):
            return None
        obj = getattr(obj, n)
    return list(obj) if isinstance(obj, tuple) else obj


def effective_values(key: str, sc, pp, cp) -> tuple[Any, Any]:
    """(value the plant uses, value the controllers use) for ``key``, read from the loaded parameter
    objects of :func:`ftx8_sim.batch.params_for` (None where that side does not have it)."""
    k = parse_key(key)
    if k.path[0] == "scenario":
        v = _lookup(sc, k.path[1:])
        plant = chain = v
    else:
        plant, chain = _lookup(pp, k.path), _lookup(cp, k.path)
    if k.index is not None:
        plant = plant[k.index] if isinstance(plant, list) else None
        chain = chain[k.index] if isinstance(chain, list) else None
    return plant, chain


def file_values(key: str, sc, config_dir, plant_config_dir=None) -> tuple[Any, Any]:
    """(value in the file the plant reads, value in the file the controllers read) for ``key``
    (None where that side reads no such file): the plant reads the scenario's vehicle and sim files
    from ``plant_config_dir`` (default ``config_dir``), the controllers its vehicle and control files
    from ``config_dir`` (``ftx8_sim.batch.params_for``), both the scenario. What the strict loaders then
    load from them (:func:`effective_values` reads the loaded objects; this reads only the files)."""
    k = parse_key(key)
    pdir = config_dir if plant_config_dir is None else plant_config_dir
    if k.file.startswith("scenarios/"):
        v = nominal_value(config_dir, key)
        return v, v
    plant = nominal_value(pdir, key) if k.file in (sc.vehicle_file, sc.sim_file) else None
    chain = nominal_value(config_dir, key) if k.file in (sc.vehicle_file, sc.control_file) else None
    return plant, chain


def nominal_value(config_dir, key: str):
    """The value ``key`` has in the files of ``config_dir`` (ConfigError naming file and key if absent)."""
    k = parse_key(key)
    path = Path(config_dir) / k.file
    if not path.is_file():
        raise ConfigError(f"{path}: key {key!r}: no such parameter file in {config_dir}")
    node = load_yaml(path)
    for name in k.doc_path:
        if not isinstance(node, dict) or name not in node:
            raise ConfigError(f"{path}: key {key!r} does not exist (no {name!r})")
        node = node[name]
    if k.index is not None:
        if not isinstance(node, list) or not -len(node) <= k.index < len(node):
            raise ConfigError(f"{path}: key {key!r}: index {k.index} out of range for {node!r}")
        node = node[k.index]
    return node


def snapshot(config_dir) -> dict[str, str]:
    """Every YAML file of ``config_dir`` (relative path -> text): what a worker needs to rebuild it."""
    base = Path(config_dir)
    files = sorted(p for p in base.rglob("*.y*ml") if p.is_file() and "__pycache__" not in p.parts)
    if not files:
        raise ConfigError(f"{base}: no parameter files")
    return {str(p.relative_to(base)): p.read_text() for p in files}


_MATERIALISED: dict[str, Path] = {}


def materialise(files: Mapping[str, str]) -> Path:
    """Write a snapshot into a directory of this process (once per distinct snapshot) and return it."""
    h = hashlib.sha256(repr(sorted(files.items())).encode()).hexdigest()[:16]
    d = _MATERIALISED.get(h)
    if d is not None and d.is_dir():
        return d
    root = Path(tempfile.mkdtemp(prefix=f"ftx8-study-{h}-{os.getpid()}-"))
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    _MATERIALISED[h] = root
    return root


def run_dirs(base: Path, work: Path, common: Mapping[str, Any], plant: Mapping[str, Any]) -> tuple[Path, Path | None]:
    """(config_dir, plant_config_dir) of one run under ``work``: ``common`` keys for plant and
    controllers, ``plant`` keys for the plant only (plant-model error). No copy when nothing changes."""
    cfg = base if not common else config_edit.override_config(base, work / "cfg", dict(common))
    if not plant:
        return cfg, None
    return cfg, config_edit.override_config(base, work / "plant", {**common, **plant})
