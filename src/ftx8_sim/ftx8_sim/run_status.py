"""Honest results: the run record's integrity fields and what a reader must know before
the metrics.

Every record (``simulate.py --json``, ``launch.py --json``) carries ``failsafe_s`` (longest time any
node spent with an input in failsafe), ``rejected`` (input samples rejected, per topic, summed over
the nodes that receive it), ``slips`` (free-running: times the simulator dropped real time; 0 in
lock-step) and ``status``: ``ok`` or what went wrong, ``; ``-separated. A run that completed but is
not ``ok`` ends the scripts with :data:`EXIT_UNCLEAN`. A free-running graph's record also has
``start_lag_s``: how long after the run start (``/ftx8/run/start``) the admittance first stepped
knowing it (None: never); past ``start_lag_limit_s`` (its ``max_age_s + hold_s``) its reference r_q(t) began
late, and the run is not clean. ``command_lost_s`` is the longest time the simulated vehicle went
without a fresh rotor command and ``command_loss_reaction`` what it then did of its own
(``ftx8_sim.command_loss``: hold, land, disarm; ``none`` without a loss): a run with a loss is not
clean.
"""
from __future__ import annotations

import math

__all__ = ["EXIT_UNCLEAN", "INTEGRITY_KEYS", "PAPER_T_END", "merge_stats", "status_of", "notes"]

#: the integrity fields every record carries beside metrics.RECORD_KEYS
INTEGRITY_KEYS = ("failsafe_s", "rejected", "slips", "command_lost_s", "command_loss_reaction", "status")
#: exit code of launch.py / simulate.py for a run that completed but was not clean
EXIT_UNCLEAN = 3
#: s, the duration of the paper's runs (Section 4), which Tables 3 and 4 report
PAPER_T_END = 40.0


def merge_stats(stats: dict) -> dict:
    """``{node: run_stats}`` -> the record's ``failsafe_s``, ``rejected``, ``slips``,
    ``command_lost_s``, ``command_loss_reaction`` (the plant's)."""
    rejected: dict[str, int] = {}
    failsafe_s, slips = 0.0, 0
    lost_s, reaction = 0.0, "none"
    lag = {}
    for s in stats.values():
        lost_s = max(lost_s, float(s.get("command_lost_s", 0.0)))
        if s.get("command_loss_reaction", "none") != "none":
            reaction = s["command_loss_reaction"]
        for tp, n in s.get("rejected", {}).items():
            rejected[tp] = rejected.get(tp, 0) + int(n)
        failsafe_s = max(failsafe_s, float(s.get("failsafe_s", 0.0)))
        slips += int(s.get("slips", 0))
        if "start_lag_s" in s:   # free-running admittance (ftx8_control.nodes.stages)
            lag = dict(start_lag_s=s["start_lag_s"], start_lag_limit_s=float(s["start_lag_limit_s"]))
    return dict(failsafe_s=failsafe_s, rejected=rejected, slips=slips, command_lost_s=lost_s,
                command_loss_reaction=reaction, **lag)


def status_of(record: dict, missing=()) -> str:
    """``ok`` or the problems of a completed run (``missing``: nodes that reported no statistics)."""
    bad = []
    if record.get("failsafe_s", 0.0) > 0:
        bad.append(f"failsafe {record['failsafe_s']:.3f} s")
    n_rej = sum(record.get("rejected", {}).values())
    if n_rej:
        bad.append(f"{n_rej} input samples rejected")
    if record.get("command_loss_reaction", "none") != "none":
        bad.append(f"command lost {record.get('command_lost_s', math.nan):.3f} s (the vehicle flew its own "
                   f"{record['command_loss_reaction']})")
    if record.get("slips", 0):
        bad.append(f"{record['slips']} slips (real time dropped)")
    if "start_lag_s" in record:
        lag = record["start_lag_s"]
        if lag is None:
            bad.append("the run start never reached the admittance (its reference held r_q(0))")
        elif lag > record.get("start_lag_limit_s", math.inf):
            bad.append(f"the run start reached the admittance {lag * 1e3:.0f} ms late (its reference "
                       "held r_q(0) meanwhile)")
    if record.get("diverged"):
        bad.append("diverged (non-finite state)")
    if missing:
        bad.append(f"no statistics from {sorted(missing)}")
    return "; ".join(bad) or "ok"


def notes(record: dict, window=None) -> list[str]:
    """Lines to print above the metrics: why they are NaN, and whether they compare with the paper."""
    out = []
    if record.get("status", "ok") != "ok":
        out.append(f"RUN NOT CLEAN: {record['status']}; the metrics below are not a clean result")
    metric_nan = all(not math.isfinite(record.get(k, math.nan)) for k in ("MAE_a", "F_max", "F_MA", "xi_max"))
    if metric_nan and record.get("case") == "sysid":
        out.append("metrics NaN: the sysid scenario (the identification flight) has no contact; its "
                   "bag is for scripts/identify.py (docs/sysid.md)")
    elif metric_nan:
        sim_s = record.get("sim_s", math.nan)
        if window is not None and sim_s < window[0]:
            out.append(f"metrics NaN: the run ended at t = {sim_s:g} s, before the contact window "
                       f"[{window[0]:g}, {window[1]:g}] s")
        else:
            out.append("metrics NaN: the contact force never exceeded 1 mN inside the contact window "
                       "(no contact, so no T_c)")
    elif abs(record.get("sim_s", PAPER_T_END) - PAPER_T_END) > 1e-9:
        out.append(f"note: this run lasted {record['sim_s']:g} s; the paper's values are for "
                   f"{PAPER_T_END:g}-s runs (the contact window may be cut short)")
    return out
