"""The latch-aware servo model (issue #4): closed-loop figures and the frame-phase lock.

Run: .venv/bin/python scripts/latch_study.py [--seeds 1,2,3] [--duration 20] [what ...]
→ markdown on stdout.  ``what``: ``vehicle`` (the default controller against the latch
model, estimated and true frame phase), ``model`` (the models' tilt against the plant's
mechanism tilt), ``lock`` (lock time and phase error of the estimate), ``perturbed``
(the perturbed servos of docs/control.md).  The true phase is read from the simulated
servo (a hook of this script, nothing of it in the product).
"""

import argparse
import math
import statistics
from typing import Any

from stewart_balance.config import config_from_mapping
from stewart_balance.control.loop import ControlStep
from stewart_balance.sim.simulator import simulate

LATCH: dict[str, Any] = {"servo_latch_model": True}


def _cfg(controller: dict[str, Any], motor: dict[str, Any] | None = None, rate: float = 0.0) -> Any:
    c = dict(controller)
    if rate:
        c["rate_hz"] = rate
    return config_from_mapping({"motor": {"model": "servo", **(motor or {})}, "controller": c})


def true_phase(step: ControlStep, plant: Any, dt_s: float) -> float:
    """The simulated servos' frame phase on the latch model's clock (s): its interval
    [k·dt, (k+1)·dt) is [t_k−1, t_k) of the plant, so one tick later."""
    m0 = plant.motors[0]
    return float((m0.frame_phase_s + dt_s) % m0.frame_period_s)


def _true_phase_hook(dt_s: float) -> Any:
    """An on_setup hook that gives the latch model the true frame phase."""

    def hook(step: ControlStep, plant: Any) -> None:
        lm = step.latch_model
        if lm is not None:
            lm.frame.known_phase_s = true_phase(step, plant, dt_s)
            lm.frame.reset()

    return hook


def metric(r: Any, cfg: Any, scenario: str) -> float:
    if scenario == "step":
        s = r.metrics(0.0, cfg.scenario.step_time_s).get("settling_time_s")
        return math.inf if s is None else float(s)
    if scenario == "level-hold":
        return float(r.metrics(2.0)["platform_tilt_rms_deg"])
    return float(r.metrics(2.0)["tilt_rms_ratio_percent"])


def run(
    controller: dict[str, Any],
    scenario: str,
    duration: float,
    seeds: list[int],
    *,
    true_phase: bool = False,
    motor: dict[str, Any] | None = None,
    rate: float = 0.0,
) -> list[float]:
    cfg = _cfg(controller, motor, rate)
    out = []
    for seed in seeds:
        r = simulate(
            cfg,
            scenario,
            duration,
            seed,
            on_setup=_true_phase_hook(1.0 / cfg.controller.rate_hz) if true_phase else None,
        )
        out.append(metric(r, cfg, scenario))
    return out


def fmt(values: list[float], unit: str = " %") -> str:
    if any(math.isinf(v) for v in values):
        return "does not settle"
    return f"{statistics.fmean(values):.2f}{unit} ({', '.join(f'{v:.2f}' for v in values)})"


def model_error(controller: dict[str, Any], seed: int, duration: float, true_phase: bool) -> float:
    """RMS (deg) of the model's tilt minus the plant's mechanism tilt, after 2 s."""
    cfg = _cfg(controller)
    rec: list[tuple[float, float, float, float]] = []
    held: list[Any] = []

    def setup(step: ControlStep, plant: Any) -> None:
        held[:] = [step, plant]
        if true_phase:
            _true_phase_hook(1.0 / cfg.controller.rate_hz)(step, plant)

    def on_step(args: Any, cmds: Any) -> None:
        step, plant = held
        pose = plant.mech_pose
        rec.append((step.mechanism.roll, step.mechanism.pitch, pose[3], pose[4]))

    simulate(cfg, "vehicle", duration, seed, on_setup=setup, on_step=on_step)
    n0 = int(2.0 * cfg.controller.rate_hz)
    best = math.inf
    # the model's tilt is meant to be late by the estimate's delay: report the best lag
    for lag in range(0, 8):
        s = 0.0
        n = 0
        for k in range(n0, len(rec)):
            a = rec[k]
            b = rec[k - lag]
            s += (a[0] - b[2]) ** 2 + (a[1] - b[3]) ** 2
            n += 1
        best = min(best, math.degrees(math.sqrt(s / n)))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("what", nargs="*", default=["vehicle"])
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    dur = args.duration
    if "model" in args.what:
        for name, ctl, tp in (
            ("delay + lag (default)", {}, False),
            ("latch model, true phase", LATCH, True),
            ("latch model, estimated phase", LATCH, False),
        ):
            e = [model_error(ctl, s, dur, tp) for s in seeds]
            print(f"| model error {name} | {fmt(e, '°')} |", flush=True)
    if "vehicle" in args.what:
        for name, ctl, tp in (
            ("default", {}, False),
            ("latch model, true phase", LATCH, True),
            ("latch model, estimated phase", LATCH, False),
        ):
            print(f"| {name} | {fmt(run(ctl, 'vehicle', dur, seeds, true_phase=tp))} |", flush=True)
    if "scenarios" in args.what:
        for name, ctl in (("default", {}), ("latch model", LATCH)):
            cells = []
            for scen, d in (("vehicle", dur), ("sine", 10.0), ("step", 5.0), ("level-hold", 10.0)):
                unit = {"step": " s", "level-hold": "°"}.get(scen, " %")
                cells.append(fmt(run(ctl, scen, d, seeds), unit))
            print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
    if "perturbed" in args.what:
        print("| servo plant | default | latch model, datasheet | latch model, identified |")
        print("|---|---|---|---|")
        for name, motor, rate, identified in PERTURBED:
            a = fmt(run({}, "vehicle", dur, seeds, motor=motor, rate=rate))
            b = fmt(run(LATCH, "vehicle", dur, seeds, motor=motor, rate=rate))
            c = (
                fmt(run({**LATCH, **identified}, "vehicle", dur, seeds, motor=motor, rate=rate))
                if identified
                else "(as datasheet)"
            )
            print(f"| {name} | {a} | {b} | {c} |", flush=True)
    if "sensitivity" in args.what:
        print("| latch model setting off (nominal servo) | vehicle |")
        print("|---|---|")
        for name, over in SENSITIVITY:
            print(f"| {name} | {fmt(run({**LATCH, **over}, 'vehicle', dur, seeds))} |", flush=True)


# (name, [motor] overrides, loop rate (0: 500 Hz), the latch model's settings identified)
PERTURBED: tuple[tuple[str, dict[str, Any], float, dict[str, Any]], ...] = (
    ("as simulated", {}, 0.0, {}),
    (
        "0.14 s/60° servo",
        {"servo_speed_s_per_60deg": 0.14},
        0.0,
        {"servo_model_speed_s_per_60deg": 0.14},
    ),
    (
        "12° proportional band",
        {"servo_proportional_band_deg": 12.0},
        0.0,
        {"servo_model_proportional_band_deg": 12.0},
    ),
    (
        "6° proportional band",
        {"servo_proportional_band_deg": 6.0},
        0.0,
        {"servo_model_proportional_band_deg": 6.0},
    ),
    ("200 Hz loop", {}, 200.0, {}),
    ("333 Hz loop", {}, 1000.0 / 3.0, {}),
    ("1.5× inertia", {"servo_inertia_kgm2": 3e-3}, 0.0, {"servo_model_inertia_kgm2": 3e-3}),
)
SENSITIVITY: tuple[tuple[str, dict[str, Any]], ...] = (
    ("as identified (the plant's values)", {}),
    ("proportional band 8° (−11 %)", {"servo_model_proportional_band_deg": 8.0}),
    ("proportional band 10° (+11 %)", {"servo_model_proportional_band_deg": 10.0}),
    ("speed 0.155 s/60° (−9 %)", {"servo_model_speed_s_per_60deg": 0.155}),
    ("speed 0.185 s/60° (+9 %)", {"servo_model_speed_s_per_60deg": 0.185}),
    ("inertia 1.6e-3 (−20 %)", {"servo_model_inertia_kgm2": 1.6e-3}),
    ("inertia 2.4e-3 (+20 %)", {"servo_model_inertia_kgm2": 2.4e-3}),
    ("dead band 0°", {"servo_model_dead_band_deg": 0.0}),
    ("dead band 0.9°", {"servo_model_dead_band_deg": 0.9}),
    ("Coulomb friction 0", {"servo_model_coulomb_nm": 0.0}),
    ("frame lag −1 ms", {"servo_frame_lag_s": 0.002}),
    ("frame lag +1 ms", {"servo_frame_lag_s": 0.004}),
    ("output delay 1 tick (−1)", {"servo_model_output_delay_s": 0.002}),
    ("output delay 3 ticks (+1)", {"servo_model_output_delay_s": 0.006}),
)


if __name__ == "__main__":
    main()
