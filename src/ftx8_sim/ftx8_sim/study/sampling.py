"""Sampling a study's parameter space: full grid, independent random draws, Latin hypercube.

Deterministic: the points depend only on the study file (``seed`` feeds ``numpy.random.default_rng``),
never on the engine, the worker count or the order runs finish in. Each point then runs once per
sensor seed (``seeds``) and per case x controller (:func:`runs`).
"""
from __future__ import annotations

import itertools
import math

import numpy as np

from .spec import Parameter, Study

__all__ = ["unit_points", "points", "runs"]


def _grid_axis(p: Parameter) -> list:
    if p.values is not None:
        return list(p.values)
    if p.n == 1:
        return [math.sqrt(p.lo * p.hi) if p.log else 0.5 * (p.lo + p.hi)]
    u = np.linspace(0.0, 1.0, p.n)
    return [_from_unit(p, float(x)) for x in u]


def _from_unit(p: Parameter, u: float):
    """The parameter value at u in [0, 1) (its quantile for a uniform / log-uniform range)."""
    if p.values is not None:
        return p.values[min(int(u * len(p.values)), len(p.values) - 1)]
    if p.log:
        v = math.exp(math.log(p.lo) + u * (math.log(p.hi) - math.log(p.lo)))
    else:
        v = p.lo + u * (p.hi - p.lo)
    v = float(min(max(v, p.lo), p.hi))
    return int(round(v)) if _whole(p) else v


def _whole(p: Parameter) -> bool:
    """A config key with an integer nominal value, written as it is sampled: integer samples."""
    return p.integer and p.kind == "key" and not p.scale


def unit_points(study: Study) -> np.ndarray:
    """(samples, parameters) array in [0, 1) for random and lhs sampling."""
    rng = np.random.default_rng(study.seed)
    n, d = study.samples, len(study.parameters)
    if study.sampling == "random":
        return rng.random((n, d))
    # Latin hypercube: one point in each of n equal strata per dimension, strata paired at random
    u = np.empty((n, d))
    for j in range(d):
        u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    return u


def points(study: Study) -> list[dict]:
    """The study's points: [{parameter name: value}] in a fixed order (grid: the last parameter
    varies fastest)."""
    if study.sampling == "grid":
        axes = [_grid_axis(p) for p in study.parameters]
        return [dict(zip((p.name for p in study.parameters), combo)) for combo in itertools.product(*axes)]
    u = unit_points(study)
    return [{p.name: _from_unit(p, float(u[i, j])) for j, p in enumerate(study.parameters)}
            for i in range(study.samples)]


def runs(study: Study) -> list[dict]:
    """Every run of the study, in id order: ``run`` (unique id), ``sample`` (point x seed), ``point``,
    ``seed`` (sensor seed or None), ``case``, ``controller``, the parameter values ``inputs`` and what
    they set: ``alpha`` / ``scenario`` overrides, ``common`` config keys (plant and controllers),
    ``plant`` config keys (plant only)."""
    out = []
    seeds = study.seeds or (None,)
    fixed = dict(study.fixed)
    rid = 0
    for i, pt in enumerate(points(study)):
        for j, s in enumerate(seeds):
            sample = i * len(seeds) + j
            common, plant, scen = dict(fixed), {}, {}
            for p in study.parameters:
                v = pt[p.name]
                if p.kind == "scenario":
                    scen[p.label] = v
                else:
                    (plant if p.plant_only else common).update(p.assignments(v))
            if s is not None:
                common[study.seed_key] = s
            alpha = scen.pop("alpha", None)
            for case in study.cases:
                for ctrl in study.controllers:
                    out.append(dict(run=rid, sample=sample, point=i, seed=s, case=case, controller=ctrl,
                                    inputs=dict(pt), alpha=alpha, scenario=dict(scen), common=dict(common),
                                    plant=dict(plant)))
                    rid += 1
    return out
