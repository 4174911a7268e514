"""The latch model's runaway guard (control/servo_latch.py ``ServoLatchModel.follow``,
``[controller] servo_latch_guard_*``; docs/control.md, "The latch-aware servo model").

The loop command -> model tilt -> inferred base -> command has gain above one with the latch
model; only the servos' real motion cancels it.  The guard takes the trust away while the
motor commands change faster than a servo can follow."""

import dataclasses
import math
from typing import Any

import numpy as np

from stewart_balance.analysis import faults as fm
from stewart_balance.analysis.bench import record_closed_loop
from stewart_balance.config import Config, config_from_mapping
from stewart_balance.control.loop import ControlStep
from stewart_balance.errors import ConfigError
from stewart_balance.sim.simulator import simulate

ONSET_S = 3.0
# The default controller's peak with leg 0 jammed for 1 s (tests/test_fault_matrix.py's
# sim-motor-jam, vehicle seed 1: 4.19°); the latch model without the guard reaches 7.69°,
# with it 4.10°.  0.3° of margin over the default's own peak.
DEFAULT_JAM_PEAK_DEG = 4.19
JAM_MARGIN_DEG = 0.3


def _latch_cfg(**controller: Any) -> Config:
    return config_from_mapping({"controller": {"servo_latch_model": True, **controller}})


def _jammed_run(cfg: Config) -> tuple[float, int]:
    """vehicle, seed 1, 6 s, leg 0 jammed from 3 s for 1 s: the largest platform tilt from
    the onset to 1 s after the end (°) and the guard's trips."""
    held: list[ControlStep] = []
    plan = fm.SimFaultPlan((), {0: fm.MotorStall(ONSET_S, 1.0)}, ())
    r = simulate(cfg, "vehicle", 6.0, 1, faults=plan, on_setup=lambda s, p: held.append(s))
    sig = r.signals
    tilt = fm.tilt_deg(sig["platform_roll_rad"], sig["platform_pitch_rad"])
    peak = fm.max_in_window(sig["time_s"], tilt, ONSET_S, ONSET_S + 2.0)
    lm = held[0].latch_model
    assert lm is not None
    return peak, lm.guard_trips


def test_a_jammed_servo_trips_the_guard_and_the_peak_stays_the_defaults() -> None:
    peak, trips = _jammed_run(_latch_cfg())
    assert trips >= 1
    assert peak <= DEFAULT_JAM_PEAK_DEG + JAM_MARGIN_DEG, peak  # degrees
    # The same run without the guard leaves that bound (the loop through the model runs
    # away): the bound is one this test can miss.
    unguarded, none = _jammed_run(_latch_cfg(servo_latch_guard_rate_rad_s=0.0))
    assert none == 0
    assert unguarded > DEFAULT_JAM_PEAK_DEG + JAM_MARGIN_DEG, unguarded


def test_a_fault_free_vehicle_run_never_trips_it() -> None:
    # seed 3: the largest guard statistic of seeds 1-6 (23 rad/s against the 60 rad/s rate)
    held: list[ControlStep] = []
    cfg = _latch_cfg()
    r = simulate(cfg, "vehicle", 20.0, 3, on_setup=lambda s, p: held.append(s))
    lm = held[0].latch_model
    assert lm is not None
    assert lm.guard_trips == 0
    # and the figure is the latch model's (3.14 % on seed 3; the default's is 7.51 %)
    assert r.metrics(2.0)["tilt_rms_ratio_percent"] < 3.3


def _replay(step: ControlStep, inputs: list[tuple[Any, ...]], at: int) -> np.ndarray:
    """The step's commands over ``inputs`` from a reset, gyro x of tick ``at`` + 1e-12 rad/s."""
    step.reset()
    out = []
    for k, a in enumerate(inputs):
        if k == at:
            a = (*a[:3], a[3] + 1e-12, *a[4:])
        out.append(step.step(*a))
    return np.array(out)


def _replay_spread(cfg: Config) -> tuple[float, int]:
    """scripts/replay_sensitivity.py's measure, the change at tick 600: the largest command
    difference (rad) and the guard's trips in the changed replay."""
    cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, calibrate_s=0.0))
    step, inputs, _ = record_closed_loop(cfg, "servo_latch", 2000)
    base = _replay(step, inputs, -1)
    moved = _replay(step, inputs, 600)
    lm = step.latch_model
    assert lm is not None
    return float(np.abs(base - moved).max()), lm.guard_trips


def test_a_replay_without_plant_keeps_the_commands_bounded() -> None:
    spread, trips = _replay_spread(Config())
    assert trips >= 1
    # 2.1e-10 rad measured (the default step: 7.7e-12); without the guard 1.95 rad
    assert spread < 1e-8, spread  # rad
    cfg = Config()
    off = dataclasses.replace(
        cfg, controller=dataclasses.replace(cfg.controller, servo_latch_guard_rate_rad_s=0.0)
    )
    unguarded, _ = _replay_spread(off)
    assert unguarded > 0.1, unguarded  # rad: the bound above is one this test can miss


def test_the_guard_settings_are_validated() -> None:
    for key, bad in (
        ("servo_latch_guard_rate_rad_s", -1.0),
        ("servo_latch_guard_tau_s", 0.0),
        ("servo_latch_guard_hold_s", math.nan),
    ):
        try:
            config_from_mapping({"controller": {key: bad}})
        except ConfigError as e:
            assert key in str(e)
        else:
            raise AssertionError(f"{key} = {bad} accepted")
