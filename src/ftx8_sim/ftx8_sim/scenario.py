"""Scenarios as configuration: the Section 4 contact cases y_b and z_b, and the identification flight.

A scenario file (``config/scenarios/<name>.yaml``, ROS 2 layout, section ``scenario``) fully describes a
run together with the vehicle, sim and control files it names: start point, beam-tip reference
p_T0, arm axis a_b, beam scaling alpha, approach trajectory, duration and step. Runs are deterministic.

:data:`CASES` are the paper's Section 4 cases, what the tables, the reproduction, the studies, the
sweeps and the figures iterate over. :data:`SCENARIOS` adds ``sysid`` (docs/sysid.md): hover, then
per-axis steps in the position and yaw setpoints, no contact; its file has a second section,
``excitation`` (:class:`ftx8_control.excitation.ExcitationParams`), and it loads as a
:class:`SysidScenarioParams`, whose :attr:`~SysidScenarioParams.reference` is that excitation.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from ftx8_control.excitation import ExcitationParams, excitation_duration
from ftx8_control.reference import ReferenceParams
from ftx8_interfaces_py.config import (ConfigError, default_config_dir, from_dict, node_params, to_dict,
                                       with_overrides, param)

__all__ = ["ScenarioParams", "SysidScenarioParams", "load_scenario", "CASES", "SYSID", "SCENARIOS",
           "CONFIG_DIR", "scenario_path"]

#: the default config directory: the repository's config/ (editable), share/ftx8_sim/config (installed)
CONFIG_DIR = default_config_dir("ftx8_sim")
#: the paper's Section 4 cases (Tables 3, 4; reproduction, studies, sweeps, figures)
CASES = ("yb", "zb")
#: the identification flight (docs/sysid.md), no contact
SYSID = "sysid"
#: every scenario of config/scenarios/
SCENARIOS = CASES + (SYSID,)


@dataclasses.dataclass(frozen=True)
class ScenarioParams:
    """One Section 4 run. Times in s, positions in m (NED)."""

    name: str = param("-", "case name: yb (a_b = y_b), zb (a_b = z_b) or sysid (the identification flight)",
                      choices=SCENARIOS)
    a_b: tuple[float, ...] = param("-", "unit contact-arm axis in F_b (Sec. 4.1: [0 1 0], 4.2: [0 0 1])",
                                   ge=-1.0, le=1.0, length=3)
    alpha: float = param("-", "beam matrices scaling M_B, C_B, K_B <- alpha (Sec. 4.1)", gt=0.0, le=10.0)
    alphas: tuple[float, ...] = param("-", "the paper's alpha set for this case (Tables 3, 4)", gt=0.0)
    p_start: tuple[float, ...] = param("m", "initial position p_n(0) (Sec. 4: origin)", length=3)
    psi0: float = param("rad", "initial and reference yaw", ge=-3.1416, le=3.1416)
    p_T0: tuple[float, ...] = param("m", "undeformed beam-tip position p_T0,n (Sec. 4: [1 1 -1])", length=3)
    T_arr: float = param("s", "arrival time at p_T0 (Sec. 4: 10)", gt=0.0)
    T_approach: float = param("s", "duration of the quintic (minimum-jerk) approach, must end before T_arr",
                              gt=0.0)
    t_end: float = param("s", "simulated duration (contact ends at T1 + 2 T_ramp + T_hold = 36 s)", gt=0.0)
    dt: float = param("s", "control period T_s = plant step (Sec. 4: 1 ms)", gt=0.0, le=0.01)
    controller: str = param("-", "default controller: fa (eq. 5) or aa (Sec. 3.2)", choices=("fa", "aa"))
    vehicle_file: str = param("-", "vehicle parameter file, relative to the config directory")
    sim_file: str = param("-", "plant (beam, contact, arm) parameter file, relative to the config dir")
    control_file: str = param("-", "controller parameter file, relative to the config directory")

    def validate(self) -> None:
        n = sum(a * a for a in self.a_b) ** 0.5
        if abs(n - 1.0) > 1e-9:
            raise ConfigError(f"a_b = {list(self.a_b)} must be a unit vector (norm {n:.6g})")
        if self.T_approach >= self.T_arr:
            raise ConfigError(f"T_approach = {self.T_approach} must be < T_arr = {self.T_arr}")
        if self.name == SYSID and not isinstance(self, SysidScenarioParams):
            raise ConfigError("name = 'sysid': the identification scenario needs its section 'excitation' "
                              "(ftx8_control.excitation.ExcitationParams)")

    @property
    def reference(self) -> ReferenceParams:
        """The controllers' reference r_q(t) for this run (``ftx8_control.reference``): the same
        start, target, approach time and yaw the plant starts from and places the beam at."""
        return ReferenceParams(p_start=self.p_start, p_T0=self.p_T0, T_approach=self.T_approach,
                               psi0=self.psi0)

    def path(self, which: str, config_dir=None) -> Path:
        """Absolute path of ``vehicle_file``/``sim_file``/``control_file``."""
        base = Path(config_dir) if config_dir is not None else CONFIG_DIR
        return base / getattr(self, which)


@dataclasses.dataclass(frozen=True)
class SysidScenarioParams(ScenarioParams):
    """The identification scenario ``sysid``: a scenario's keys (``name: sysid``; the beam put out of
    reach, so no contact) and the excitation reference the controllers fly (docs/sysid.md)."""

    excitation: ExcitationParams = param("-", "the identification reference (ftx8_control.excitation), "
                                              "file section excitation")

    def validate(self) -> None:
        super().validate()
        if self.name != SYSID:
            raise ConfigError(f"name = {self.name!r}: a scenario with an excitation section must be named 'sysid'")
        for key in ("p_start", "psi0"):
            if getattr(self.excitation, key) != getattr(self, key):
                raise ConfigError(f"excitation.{key} = {getattr(self.excitation, key)!r} must equal "
                                  f"scenario.{key} = {getattr(self, key)!r}")

    @property
    def reference(self) -> ExcitationParams:
        """The controllers' reference r_q(t): the excitation (``ftx8_control.excitation``)."""
        return self.excitation


def scenario_path(case: str, config_dir=None) -> Path:
    base = Path(config_dir) if config_dir is not None else CONFIG_DIR
    p = Path(case)
    if p.suffix in (".yaml", ".yml"):
        return p
    if case not in SCENARIOS:
        raise ConfigError(f"unknown scenario {case!r}: expected one of {list(SCENARIOS)} or a .yaml path")
    return base / "scenarios" / f"{case}.yaml"


def _load_file(path: Path) -> ScenarioParams:
    """The scenario file ``path`` strictly: section ``scenario``, and for ``name: sysid`` the section
    ``excitation`` too, whose end ``t_end`` must cover (a shorter run is an override)."""
    params = node_params(path)
    if "scenario" not in params:
        raise ConfigError(f"{path}: /**.ros__parameters: missing section 'scenario'; sections present: "
                          f"{sorted(params)}")
    d = params["scenario"]
    name = d.get("name") if isinstance(d, dict) else None
    if name != SYSID:
        if "excitation" in params:
            raise ConfigError(f"{path}: section 'excitation' belongs to the scenario 'sysid', not to "
                              f"scenario.name = {name!r}")
        return from_dict(ScenarioParams, d, where=f"{path}: scenario")
    if "excitation" not in params:
        raise ConfigError(f"{path}: scenario.name = 'sysid': missing section 'excitation' "
                          f"(ftx8_control.excitation.ExcitationParams); sections present: {sorted(params)}")
    ex = from_dict(ExcitationParams, params["excitation"], where=f"{path}: excitation")
    sc = from_dict(SysidScenarioParams, {**d, "excitation": to_dict(ex)}, where=f"{path}: scenario")
    need = excitation_duration(ex)
    if sc.t_end + 1e-9 < need:
        raise ConfigError(f"{path}: scenario.t_end = {sc.t_end}: must be >= {need:.3f} s (the excitation's end)")
    return sc


def load_scenario(case: str, alpha: float | None = None, config_dir=None, **overrides) -> ScenarioParams:
    """Load ``config/scenarios/<case>.yaml`` (or a path) strictly; ``alpha``/``overrides`` re-checked.
    ``sysid`` gives a :class:`SysidScenarioParams`."""
    sc = _load_file(scenario_path(case, config_dir))
    changes = dict(overrides)
    if alpha is not None:
        changes["alpha"] = float(alpha)
    if changes:
        sc = with_overrides(sc, where=f"{scenario_path(case, config_dir)}: scenario (override)", **changes)
    return sc
