"""Config directories for tests that need a property of the run, not the paper's timing."""
from __future__ import annotations

from pathlib import Path

from ftx8_interfaces_py.config import default_config_dir
from ftx8_interfaces_py.config.edit import override_config

#: contact start (arm motion and contact wrench, sim.yaml arm.T1) and arrival time in an early-contact run
EARLY_T1 = 3.0
#: its approach (the scenarios' quintic): 2 s over the sqrt(3) m of Section 4, peak 2.5 m/s^2
EARLY_T_APPROACH = 2.0


def early_contact_config(dest: Path) -> Path:
    """A copy of the repository's config/ with contact at ``EARLY_T1`` = 3 s instead of the paper's
    10 s (both cases' ``T_arr`` and ``T_approach``, and ``arm.T1``), so a run that must reach contact
    takes 4 s of sim time instead of 11. Fixed admittance (FA) meets the beam 0.18 s after T1 (y_b);
    adaptive admittance is not at rest by then (its 3-s reference model needs the 7 s the paper's
    timing leaves, docs/paper-notes.md, note 10): on y_b it never touches the beam before 4 s, on z_b
    it pushes near F_max,c. Fine for "the graph equals the batch runner"; not for the paper's numbers."""
    ov = {"sim.yaml:ftx8_sim.arm.T1": EARLY_T1}
    for case in ("yb", "zb"):
        ov[f"scenarios/{case}.yaml:/**.scenario.T_arr"] = EARLY_T1
        ov[f"scenarios/{case}.yaml:/**.scenario.T_approach"] = EARLY_T_APPROACH
    return override_config(default_config_dir("ftx8_sim"), dest, ov)
