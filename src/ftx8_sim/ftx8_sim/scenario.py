"""Section 4 scenarios as configuration: the y_b and z_b contact cases.

A scenario file (``config/scenarios/<case>.yaml``, ROS 2 layout, section ``scenario``) fully describes a
run together with the vehicle, sim and control files it names: start point, beam-tip reference
p_T0, arm axis a_b, beam scaling alpha, approach trajectory, duration and step. Runs are deterministic.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from ftx8_interfaces_py.config import ConfigError, default_config_dir, load_section, with_overrides, param

__all__ = ["ScenarioParams", "load_scenario", "CASES", "CONFIG_DIR", "scenario_path"]

#: the default config directory: the repository's config/ (editable), share/ftx8_sim/config (installed)
CONFIG_DIR = default_config_dir("ftx8_sim")
CASES = ("yb", "zb")


@dataclasses.dataclass(frozen=True)
class ScenarioParams:
    """One Section 4 run. Times in s, positions in m (NED)."""

    name: str = param("-", "case name: yb (a_b = y_b) or zb (a_b = z_b)", choices=CASES)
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

    @property
    def reference(self) -> ReferenceParams:
        """The controllers' reference r_q(t) for this run (``ftx8_control.reference``): the same
        start, target, approach time and yaw the plant starts from and places the beam at.
        Imported here: ``ftx8_control.reference`` loads the compiled core (numba, seconds), which
        reading a scenario (``plot.py --paper``'s alpha) does not need."""
        from ftx8_control.reference import ReferenceParams
        return ReferenceParams(p_start=self.p_start, p_T0=self.p_T0, T_approach=self.T_approach,
                               psi0=self.psi0)

    def path(self, which: str, config_dir=None) -> Path:
        """Absolute path of ``vehicle_file``/``sim_file``/``control_file``."""
        base = Path(config_dir) if config_dir is not None else CONFIG_DIR
        return base / getattr(self, which)


def scenario_path(case: str, config_dir=None) -> Path:
    base = Path(config_dir) if config_dir is not None else CONFIG_DIR
    p = Path(case)
    if p.suffix in (".yaml", ".yml"):
        return p
    if case not in CASES:
        raise ConfigError(f"unknown scenario {case!r}: expected one of {list(CASES)} or a .yaml path")
    return base / "scenarios" / f"{case}.yaml"


def load_scenario(case: str, alpha: float | None = None, config_dir=None, **overrides) -> ScenarioParams:
    """Load ``config/scenarios/<case>.yaml`` (or a path) strictly; ``alpha``/``overrides`` re-checked."""
    sc = load_section(scenario_path(case, config_dir), ScenarioParams, "scenario")
    changes = dict(overrides)
    if alpha is not None:
        changes["alpha"] = float(alpha)
    if changes:
        sc = with_overrides(sc, where=f"{scenario_path(case, config_dir)}: scenario (override)", **changes)
    return sc
