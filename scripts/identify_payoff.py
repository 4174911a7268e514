"""The identification's payoff: the latch model with identified servo parameters.

Run: PYTHONPATH=src .venv/bin/python scripts/identify_payoff.py [--seeds 1,2,3]
[--duration 20] → markdown on stdout.  For each perturbed servo plant (docs/control.md
"Perturbed servos": a 12° proportional band, a 1.5× inertia) it runs ``identify
--dry-run`` on that plant (seed 1, three cranks), puts the identified ``servo_model_*``
settings into ``[controller]`` with ``servo_latch_model`` on, and runs ``vehicle`` on the
same plant; the datasheet's settings and the plant's own values ("identified" there) beside.
"""

import argparse
import statistics
import tomllib
from typing import Any

from stewart_balance.analysis.identify_report import snippet
from stewart_balance.analysis.servo_identify import ServoGuess, identify
from stewart_balance.config import config_from_mapping
from stewart_balance.runtime.identify import identify_session
from stewart_balance.sim.simulator import simulate

PLANTS = (
    (
        "12° proportional band",
        {"servo_proportional_band_deg": 12.0},
        {"servo_model_proportional_band_deg": 12.0},
    ),
    ("1.5× inertia", {"servo_inertia_kgm2": 3e-3}, {"servo_model_inertia_kgm2": 3e-3}),
)


def vehicle(controller: dict[str, Any], motor: dict[str, Any], seeds: list[int], dur: float) -> str:
    cfg = config_from_mapping(
        {
            "motor": {"model": "servo", **motor},
            "controller": {"servo_latch_model": True, **controller},
        }
    )
    v = [
        float(simulate(cfg, "vehicle", dur, s).metrics(2.0)["tilt_rms_ratio_percent"])
        for s in seeds
    ]
    return f"{statistics.fmean(v):.2f} % ({', '.join(f'{x:.2f}' for x in v)})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    print(
        "| servo plant | identified settings | latch model, datasheet | plant's values | "
        "identified by `identify` |"
    )
    print("|---|---|---|---|---|")
    for name, motor, true_model in PLANTS:
        cfg = config_from_mapping({"motor": motor})
        rec = identify_session(cfg, True, seed=1, handle_signals=False)
        report, _ = identify(
            rec, cfg.geometry.to_geometry(), ServoGuess.from_controller(cfg.controller)
        )
        ident = tomllib.loads(snippet(report))["controller"]
        shown = ", ".join(f"{k.removeprefix('servo_model_')} {v:.4g}" for k, v in ident.items())
        print(
            f"| {name} | {shown} | {vehicle({}, motor, seeds, args.duration)} | "
            f"{vehicle(true_model, motor, seeds, args.duration)} | "
            f"{vehicle(ident, motor, seeds, args.duration)} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
