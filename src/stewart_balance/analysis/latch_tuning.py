"""Retuning the latch model's prediction in simulation, with a given servo as the plant.

The latch-aware servo model (``[controller] servo_latch_model``, docs/control.md) needs two
things for a servo: the servo's parameters (``servo_model_*``, which ``stewart-balance
identify`` measures) and the prediction settings tuned for that servo's latency
(:data:`SETTINGS`).  :func:`tune_latch` finds the second by a Nelder-Mead search in the
simulator, the plant's servo being the one the model describes (:func:`plant_from_model`
maps the ``servo_model_*`` settings to the plant's ``[motor] servo_*``).

The objective (:func:`evaluate`): the mean ``vehicle`` tilt ratio (%) over seeds 11-14,
10 s each, plus 2 × the mean ``step`` settling time (s, each capped at 5 s) of seeds 11
and 12 — the vehicle figure alone rewards a prediction that rings after a step.  The
seeds are not the 1-3 that docs/control.md reports on, so those stay a held-out check.

This is the pure-Python simulator (sim/simulator.py), one run after another: about 2 s
per evaluation on one core of the development machine (docs/identification.md).
"""

import dataclasses
import math
import statistics
from collections.abc import Callable, Mapping
from typing import Any

from stewart_balance.config import Config
from stewart_balance.config.fields import build_section
from stewart_balance.errors import ConfigError, StewartError

# The prediction settings tuned, in the order of the search vector.
SETTINGS = (
    "servo_latch_latency_s",
    "servo_latch_accel_s2",
    "servo_latch_tracker_tau_s",
    "servo_latch_level_kp",
)
# The search's units per setting (s, 10⁻³ s², ms, rad/rad): all of order 0.1-10, so the
# start simplex's 20 % steps and the search's tolerances mean the same for each.
_SCALE = (1.0, 1e-3, 1e-3, 1.0)
# A start-simplex step for a setting that starts at 0 (in the search's units).
_ZERO_STEP = (0.005, 0.1, 1.0, 0.05)
PENALTY = 1e3  # the objective of settings the search must not take
DEFAULT_EVALS = 40  # about 1.5 min here; 80 and 150 did little better (identification.md)

# [controller] servo_model_* → [motor] setting of the simulated servo.  The dead band is
# degrees at the motor in the model, µs of pulse in the plant (converted with the plant's
# servo_pulse_us_per_90deg).  servo_model_output_delay_s is not a servo property (it is
# the attitude estimate's delay) and has no counterpart; nor has servo_model_load_nm (the
# load comes from the plant's mechanism and payload, and the kinematic plant the search runs
# on applies none: a tuning with a payload is a tuning without it).
MOTOR_FROM_MODEL = (
    ("servo_model_speed_s_per_60deg", "servo_speed_s_per_60deg"),
    ("servo_model_stall_torque_kgf_cm", "servo_stall_torque_kgf_cm"),
    ("servo_model_dead_band_deg", "servo_dead_band_us"),
    ("servo_model_proportional_band_deg", "servo_proportional_band_deg"),
    ("servo_model_inertia_kgm2", "servo_inertia_kgm2"),
    ("servo_model_viscous_nms_rad", "servo_viscous_nms_rad"),
    ("servo_model_coulomb_nm", "servo_coulomb_nm"),
)
PLANT_SOURCE = "the identified servo as the simulated plant"


class TuningError(StewartError, RuntimeError):
    """The search found no prediction settings that run on the plant."""


@dataclasses.dataclass(frozen=True)
class TuneRuns:
    """The simulation runs of the objective: ``vehicle`` seeds and length (s), ``step``
    seeds and length (s), the cap on a settling time (s; a run that does not settle
    counts as the cap) and the weight of the step term (%/s)."""

    vehicle_seeds: tuple[int, ...] = (11, 12, 13, 14)
    vehicle_s: float = 10.0
    step_seeds: tuple[int, ...] = (11, 12)
    step_s: float = 5.0
    step_cap_s: float = 5.0
    step_weight: float = 2.0


DEFAULT_RUNS = TuneRuns()


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """One point of the search: the four settings (SI), the mean vehicle ratio (%), the
    mean capped step settling time (s) and the objective; ``feasible`` False for settings
    out of their allowed ranges or a failed run (figures NaN, objective PENALTY)."""

    settings: dict[str, float]
    vehicle_percent: float
    step_s: float
    objective: float
    feasible: bool

    def to_json(self) -> dict[str, Any]:
        return {
            "settings": dict(self.settings),
            "vehicle_percent": self.vehicle_percent,
            "step_settling_s": self.step_s,
            "objective": self.objective,
            "feasible": self.feasible,
        }


@dataclasses.dataclass(frozen=True)
class TuneResult:
    """What :func:`tune_latch` found: ``start`` (the settings it began from), ``best``
    (the lowest objective seen, never above the start's), every evaluation in order."""

    start: Evaluation
    best: Evaluation
    history: tuple[Evaluation, ...]
    runs: TuneRuns

    @property
    def evaluations(self) -> int:
        return len(self.history)

    def to_json(self) -> dict[str, Any]:
        r = self.runs
        return {
            "evaluations": self.evaluations,
            "objective": (
                f"mean vehicle ratio (%) over seeds {list(r.vehicle_seeds)}, {r.vehicle_s:g} s, "
                f"+ {r.step_weight:g} x mean step settling (s, capped at {r.step_cap_s:g}) "
                f"over seeds {list(r.step_seeds)}, {r.step_s:g} s"
            ),
            "start": self.start.to_json(),
            "best": self.best.to_json(),
            "objective_history": [e.objective for e in self.history],
        }


Progress = Callable[[int, Evaluation], None]


def _section_with(cfg: Config, section: str, values: Mapping[str, object], source: str) -> Config:
    """``cfg`` with ``values`` set in ``section``, validated as a config file's would be."""
    current = getattr(cfg, section)
    table = {**dataclasses.asdict(current), **values}
    try:
        built = build_section(type(current), table, section, source)
    except ConfigError as exc:
        if exc.source is None:
            raise ConfigError(exc.key, exc.value, exc.allowed, source) from None
        raise
    return dataclasses.replace(cfg, **{section: built})


def motor_settings_from_model(
    model: Mapping[str, float], pulse_us_per_90deg: float
) -> dict[str, float]:
    """The ``[motor]`` settings of the servo that the ``[controller] servo_model_*`` settings
    in ``model`` describe (keys MOTOR_FROM_MODEL, others ignored); the dead band from
    degrees to µs with ``pulse_us_per_90deg`` (µs per 90° of servo travel)."""
    out: dict[str, float] = {}
    for src, dst in MOTOR_FROM_MODEL:
        if src not in model:
            continue
        v = float(model[src])
        if dst == "servo_dead_band_us":
            v = v / 90.0 * pulse_us_per_90deg
        out[dst] = v
    return out


def plant_from_model(cfg: Config) -> Config:
    """``cfg`` with the simulated servos (``[motor]``) made the one its ``[controller]
    servo_model_*`` settings describe, and the latch model switched on; a value the
    ``[motor]`` ranges reject is a ConfigError naming that key."""
    c = cfg.controller
    model = {src: float(getattr(c, src)) for src, _ in MOTOR_FROM_MODEL}
    motor_values: dict[str, object] = {
        "model": "servo",
        **motor_settings_from_model(model, cfg.motor.servo_pulse_us_per_90deg),
    }
    out = _section_with(cfg, "motor", motor_values, PLANT_SOURCE)
    return _section_with(out, "controller", {"servo_latch_model": True}, PLANT_SOURCE)


def settings_of(cfg: Config) -> dict[str, float]:
    """The four prediction settings of ``cfg`` (SI, by name)."""
    return {name: float(getattr(cfg.controller, name)) for name in SETTINGS}


def _figure(metrics: Mapping[str, object], key: str, missing: float) -> float:
    """``metrics[key]`` as a float; ``missing`` if it is absent or None (a step that does
    not settle has no settling time)."""
    v = metrics.get(key)
    return float(v) if isinstance(v, int | float) else missing


def _infeasible(settings: Mapping[str, float]) -> Evaluation:
    return Evaluation(dict(settings), math.nan, math.nan, PENALTY, False)


def evaluate(
    cfg: Config, settings: Mapping[str, float] | None = None, runs: TuneRuns = DEFAULT_RUNS
) -> Evaluation:
    """The objective for ``cfg`` (its plant and model) with the prediction ``settings``
    (SI; None: ``cfg``'s own).  Settings outside their allowed ranges, a tracker time
    constant not above one control tick, or a run that fails or gives a non-finite figure
    are infeasible (objective PENALTY)."""
    from stewart_balance.sim.simulator import simulate

    chosen = settings_of(cfg) if settings is None else {k: float(v) for k, v in settings.items()}
    try:
        run_cfg = _section_with(cfg, "controller", chosen, "latch tuning")
    except ConfigError:
        return _infeasible(chosen)
    if not run_cfg.controller.servo_latch_tracker_tau_s > 1.0 / run_cfg.controller.rate_hz:
        return _infeasible(chosen)
    try:
        vehicle = []
        for s in runs.vehicle_seeds:
            m = simulate(run_cfg, "vehicle", runs.vehicle_s, s).metrics(2.0)
            vehicle.append(_figure(m, "tilt_rms_ratio_percent", math.nan))
        settle = []
        for s in runs.step_seeds:
            m = simulate(run_cfg, "step", runs.step_s, s).metrics(0.0, run_cfg.scenario.step_time_s)
            settle.append(min(_figure(m, "settling_time_s", runs.step_cap_s), runs.step_cap_s))
    except StewartError:
        return _infeasible(chosen)
    v = statistics.fmean(vehicle)
    st = statistics.fmean(settle)
    obj = v + runs.step_weight * st
    if not math.isfinite(obj):
        return _infeasible(chosen)
    return Evaluation(chosen, v, st, obj, True)


MIN_EVALS = len(SETTINGS) + 1  # the start simplex
MAX_EVALS = 10000


def check_evals(evals: int, key: str = "evals") -> None:
    """A ConfigError naming ``key`` unless ``evals`` is a budget the search can use."""
    if isinstance(evals, bool) or not isinstance(evals, int) or not MIN_EVALS <= evals <= MAX_EVALS:
        raise ConfigError(
            key,
            evals,
            f"must be an integer >= {MIN_EVALS} (the start simplex of the four settings) "
            f"and <= {MAX_EVALS}",
        )


def tune_latch(
    cfg: Config,
    evals: int = DEFAULT_EVALS,
    runs: TuneRuns = DEFAULT_RUNS,
    progress: Progress | None = None,
) -> TuneResult:
    """Nelder-Mead over the four prediction settings (SETTINGS) from ``cfg``'s values, at
    most ``evals`` evaluations of :func:`evaluate` on ``cfg`` (its ``[motor]`` is the
    plant, its ``[controller]`` the model: see :func:`plant_from_model`).  ``progress(n,
    evaluation)`` after each evaluation (n from 1).  The start simplex: the start and each
    setting 20 % up."""
    from scipy.optimize import minimize

    check_evals(evals)
    x0 = [v / k for v, k in zip(settings_of(cfg).values(), _SCALE, strict=True)]
    history: list[Evaluation] = []

    def objective(x: Any) -> float:
        settings = {name: float(v) * k for name, v, k in zip(SETTINGS, x, _SCALE, strict=True)}
        e = evaluate(cfg, settings, runs)
        history.append(e)
        if progress is not None:
            progress(len(history), e)
        return e.objective

    simplex = [list(x0)]
    for i in range(len(x0)):
        v = list(x0)
        v[i] = x0[i] * 1.2 if x0[i] != 0.0 else _ZERO_STEP[i]
        simplex.append(v)
    minimize(
        objective,
        x0,
        method="Nelder-Mead",
        options={"maxfev": evals, "initial_simplex": simplex},
    )
    start = history[0]
    best = min(history, key=lambda e: e.objective)
    return TuneResult(start, best, tuple(history), runs)


@dataclasses.dataclass(frozen=True)
class Retune:
    """:func:`retune_identified`'s result: ``configured`` (the config's own model and
    prediction settings on the identified plant: the datasheet's with a default config),
    ``tuning`` (its start is the identified model with the configured prediction), the
    plant's ``[motor]`` settings and the wall time (s)."""

    configured: Evaluation
    tuning: TuneResult
    plant: dict[str, float]
    seconds: float

    def to_json(self) -> dict[str, Any]:
        return {
            "plant_motor": dict(self.plant),
            "seconds": self.seconds,
            **self.tuning.to_json(),
            "configured": self.configured.to_json(),
            "identified": self.tuning.start.to_json(),
            "tuned": self.tuning.best.to_json(),
        }


def retune_identified(
    cfg: Config,
    identified: Mapping[str, object],
    evals: int = DEFAULT_EVALS,
    runs: TuneRuns = DEFAULT_RUNS,
    progress: Progress | None = None,
) -> Retune:
    """Retune the prediction for an identified servo: ``identified`` the ``[controller]``
    settings ``identify`` wrote (servo_model_*), ``cfg`` the rest (geometry, loop rate, the
    configured prediction it starts from).  The plant's servo is the identified one
    (:func:`plant_from_model`); first the configured settings are evaluated on it (n = 1
    of ``progress``), then :func:`tune_latch` (n = 2 … evals + 1)."""
    import time

    check_evals(evals)
    t0 = time.perf_counter()
    model_cfg = plant_from_model(_section_with(cfg, "controller", identified, PLANT_SOURCE))
    configured_cfg = dataclasses.replace(
        model_cfg,
        controller=_section_with(
            cfg, "controller", {"servo_latch_model": True}, PLANT_SOURCE
        ).controller,
    )
    configured = evaluate(configured_cfg, runs=runs)
    if progress is not None:
        progress(1, configured)

    def shifted(n: int, e: Evaluation) -> None:
        if progress is not None:
            progress(n + 1, e)

    tuning = tune_latch(model_cfg, evals, runs, shifted)
    if not tuning.best.feasible:
        raise TuningError(
            "no prediction settings tried ran on the identified servo in simulation "
            f"({tuning.evaluations} evaluations from the configured ones); "
            "servo_model.toml keeps the identified settings only"
        )
    plant = {dst: float(getattr(model_cfg.motor, dst)) for _, dst in MOTOR_FROM_MODEL}
    return Retune(configured, tuning, plant, time.perf_counter() - t0)
