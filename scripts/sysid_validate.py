#!/usr/bin/env python3
"""Validate the identification on plants with known perturbed parameters (docs/sysid.md).

    scripts/sysid_validate.py --work DIR [--plants A,B,C] [--json FILE] [--no-closed-loop]

For each plant (PLANTS below: mass, lower-rotor effectiveness, motor time constant and inertia
perturbed, the sensor model on at plausible noise and latency): a copy of config/ with those values
(the plant's), the identification flight on it with the nominal controllers
(ftx8_sim.sysid.flight), the identification of its bag (ftx8_sim.sysid.estimate) and the identified
config directory (ftx8_sim.sysid.report). Then, unless --no-closed-loop, the y_b AA case (Section 4.1,
alpha = 1) on that plant three times through the batch runner (ftx8_sim.batch.run with
plant_config_dir): controllers with the nominal config/, with the identified one, and with the true
values (matched); printed: the observer's hold-mean bias (mean estimated minus mean true force along
the arm over the hold, relative; and with the observer's lag removed as in
test/sim/test_observer_accuracy.py) and the paper's metrics. Everything goes under --work; a plant whose bag or config copies are there
already is not flown or written again (a run can be resumed).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
V = "vehicle.yaml:/**.vehicle."
S = "sim.yaml:ftx8_sim.sensor."
#: plausible noise: motion capture 0.5 mm / 2 mrad, 5 mm/s, gyro 5 mrad/s at 1 kHz, ESC speed 5 rad/s
SENSOR = {S + "enabled": True, S + "latency_steps": 2, S + "noise_p": 5e-4, S + "noise_att": 2e-3,
          S + "noise_v": 5e-3, S + "noise_omega": 5e-3, S + "noise_w": 5.0}
PLANTS = {
    "A": {"mass": 0.95 * 1.13, "lower_effectiveness": 0.72, "tau_motor": 0.12, "J": [4.5e-3, 4.5e-3, 7.9e-3],
          "sensor": {}},
    "B": {"mass": 0.95 * 0.92, "lower_effectiveness": 0.86, "tau_motor": 0.18, "J": [4.6e-3, 4.4e-3, 6.44e-3],
          "sensor": {S + "seed": 2}},
    "C": {"mass": 0.95 * 1.06, "lower_effectiveness": 0.66, "tau_motor": 0.10, "J": [3.6e-3, 4.5e-3, 7.7e-3],
          "sensor": {S + "seed": 3, S + "latency_steps": 5, S + "noise_w": 10.0, S + "noise_omega": 1e-2}},
}


def hold_bias(log, arm):
    """(relative bias, relative bias with the observer's lag removed) over the hold (see the doc)."""
    import numpy as np
    from ftx8_control.observer import ObserverParams
    from ftx8_interfaces_py.config import load_section
    K_F = load_section(ROOT / "config" / "control.yaml", ObserverParams, "observer", node="observer").K_F
    ta, tb = arm.T1 + arm.T_ramp, arm.T1 + arm.T_ramp + arm.T_hold
    t = log["t"]
    hold = (t >= ta - 1e-9) & (t <= tb + 1e-9)
    a_n = log["a_n"][hold].mean(axis=0)
    f_true = -(log["f_T_n"][hold] @ a_n)
    f_est = log["w_hat"][hold, :3] @ a_n
    rel = (f_est.mean() - f_true.mean()) / f_true.mean()
    lag = (f_est[-1] - f_est[0]) / (K_F * (tb - ta))
    return float(rel), float((f_est.mean() + lag - f_true.mean()) / f_true.mean())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, required=True, help="working directory to create")
    ap.add_argument("--plants", default="A,B,C", help="comma-separated names of PLANTS (default A,B,C)")
    ap.add_argument("--json", type=Path, help="write every result here")
    ap.add_argument("--no-closed-loop", action="store_true", help="identification only")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.plants.split(",") if n.strip()]
    bad = [n for n in names if n not in PLANTS]
    if bad:
        print(f"sysid_validate.py: unknown plants {bad}; known: {sorted(PLANTS)}", file=sys.stderr)
        return 2

    from ftx8_interfaces_py.config.edit import override_config
    from ftx8_sim import batch
    from ftx8_sim.sysid import data, estimate, flight, report
    from ftx8_interfaces_py.config import load_section
    from ftx8_control.vehicle import VehicleParams

    cfg = ROOT / "config"
    vp = load_section(cfg / "vehicle.yaml", VehicleParams, "vehicle")
    current = report.current_model(cfg)
    args.work.mkdir(parents=True, exist_ok=True)

    def once(path, make):
        """``make()`` unless ``path`` exists (resume); the path."""
        if not path.exists():
            make()
        return path
    out = {}
    for name in names:
        p = PLANTS[name]
        truth = {k: p[k] for k in ("mass", "lower_effectiveness", "tau_motor", "J")}
        plant = once(args.work / f"plant_{name}", lambda: override_config(
            cfg, args.work / f"plant_{name}", {**{V + k: v for k, v in truth.items()}, **SENSOR, **p["sensor"]}))
        fl_path = args.work / f"flight_{name}.json"
        once(fl_path, lambda: fl_path.write_text(json.dumps(flight.fly(args.work / f"bag_{name}",
                                                                       plant_config_dir=plant))))
        fl = json.loads(fl_path.read_text())
        res = estimate.identify(data.read_bag(args.work / f"bag_{name}"), vp)
        once(args.work / f"identified_{name}", lambda: report.write_config(res, cfg, args.work / f"identified_{name}"))
        full_truth = {**current, **truth, "k_f": vp.k_f, "k_m": vp.k_m, "C_t": list(vp.C_t), "C_r": list(vp.C_r)}
        print(f"\n## plant {name}: {truth}, sensor {dict(SENSOR, **p['sensor'])}")
        print(f"flight: w_cmd {fl['w_cmd_min']:.0f}..{fl['w_cmd_max']:.0f} rad/s, saturated "
              f"{100 * fl['saturated_share']:.2f} %, excursion {[round(v, 3) for v in fl['max_dev_xyz_psi']]}")
        print(report.table(res, current, full_truth))
        print(f"k_m: {res['fit']['k_m']}; motor delay {res['fit']['motor']['delay_samples']} samples")
        rec = {"truth": truth, "flight": fl, "identification": res}
        if not args.no_closed_loop:
            matched = once(args.work / f"matched_{name}", lambda: override_config(cfg, args.work / f"matched_{name}", {
                V + "mass": truth["mass"], V + "J": truth["J"], V + "tau_motor": truth["tau_motor"],
                "vehicle.yaml:/**.rotor_model.effectiveness": [1.0] * 4 + [truth["lower_effectiveness"]] * 4}))
            rows = {}
            for label, cdir in (("nominal", cfg), ("identified", args.work / f"identified_{name}"),
                                ("matched", matched)):
                r, log = batch.run("yb", "aa", 1.0, log=True, log_internals=False, config_dir=cdir,
                                   plant_config_dir=plant)
                sc, pp, _cp = batch.setup("yb", "aa", 1.0, cdir, plant_config_dir=plant)
                rel, bias = hold_bias(log, pp.arm)
                rows[label] = {"hold_bias": rel, "hold_bias_lag_removed": bias,
                               **{k: r[k] for k in ("MAE_a", "F_max", "F_MA", "xi_max", "t_c")}}
            print(f"{'controllers model':<20}{'hold bias':>11}{'lag removed':>13}{'MAE_a':>10}{'F_max':>9}"
                  f"{'F_MA':>9}{'xi_max':>10}  t_c")
            for label, m in rows.items():
                print(f"{label:<20}{100 * m['hold_bias']:>+10.2f}%{100 * m['hold_bias_lag_removed']:>+12.2f}%"
                      f"{m['MAE_a']:>10.4f}{m['F_max']:>9.3f}{m['F_MA']:>9.3f}{m['xi_max']:>10.4f}  "
                      f"[{m['t_c'][0]:.3f}, {m['t_c'][1]:.3f}]")
            rec["closed_loop"] = rows
        out[name] = rec
        sys.stdout.flush()
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
