"""The fixed-step closed-loop simulator.

Per control tick k (period dt = 1/rate):

    sensor.read(true motion at t_k) → control step → motor commands
    → plant.advance over [t_k, t_k+1] (motor sub-steps, FK) → log row

The base motion and every random stream are drawn up front from the seed, so the
same seed gives the same log bit for bit.  The loop reads the wall clock only for
the progress bar, the log flushing and the real-time factor; the simulated system
never sees it.
"""

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from stewart_balance.actuators.dc_motor import DcMotor
from stewart_balance.actuators.factory import make_motor
from stewart_balance.config import Config
from stewart_balance.config.filter import CalibrationConfig
from stewart_balance.control import flags as control_flags
from stewart_balance.control.build import control_step_from_config
from stewart_balance.errors import ConfigError
from stewart_balance.estimation.calibration import calibrate_from_rest
from stewart_balance.kinematics.rotation import rotation_from_euler
from stewart_balance.sensors.mpu6050_model import Mpu6050Model, params_from_config
from stewart_balance.sim.csvlog import CsvLog
from stewart_balance.sim.plant import GRAVITY_M_S2
from stewart_balance.sim.plant_factory import make_plant
from stewart_balance.sim.results import LOG_COLUMNS, SimResult
from stewart_balance.sim.scenarios import DEFAULT_DURATION_S, make_base_motion

# Seeds of the independent random streams of one run, derived from the run's seed.
_SENSOR_STREAM = 1
_MOTOR_STREAM = 2
_SCENARIO_STREAM = 3
_BASE_SENSOR_STREAM = 4


def scenario_duration(cfg: Config, scenario: str, duration_s: float | None) -> float:
    if scenario not in DEFAULT_DURATION_S:
        raise ConfigError("--scenario", scenario, "must be one of " + ", ".join(DEFAULT_DURATION_S))
    if duration_s is not None:
        if not (math.isfinite(duration_s) and 0.0 < duration_s <= 1e6):
            raise ConfigError("--duration-s", duration_s, "must be > 0 and <= 1e6 s")
        return duration_s
    return cfg.scenario.duration_s or DEFAULT_DURATION_S[scenario]


class FaultPlan(Protocol):
    """What ``simulate(..., faults=)`` needs of a fault plan (analysis/faults.py)."""

    now_s: float  # set by the loop to the scenario time of the tick being run
    column: str  # name of the extra log column (1.0 while a fault is active)

    def wrap(self, sensor: Any, motors: tuple[Any, ...]) -> tuple[Any, tuple[Any, ...]]: ...

    def stall_ticks(self, t_s: float, dt_s: float) -> int: ...

    def active(self, t_s: float) -> bool: ...

    def summary(self) -> dict[str, object]: ...


def rest_calibration(
    sensor: Mpu6050Model,
    cfg: Config,
    dt_s: float,
    mount: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
) -> CalibrationConfig:
    """Calibrate as on hardware: the sensor at rest and level for ``calibrate_s``.

    ``mount`` (row-major R from the sensor's axes to the frame it is mounted on) rotates
    what the sensor reads into that frame before calibrating, as the control step does
    with every sample.  The same sensor instance (same offsets, same noise streams) is
    then used for the run.
    """
    n = max(1, round(cfg.plant.calibrate_s / dt_s))
    m = mount
    up = (m[6] * GRAVITY_M_S2, m[7] * GRAVITY_M_S2, m[8] * GRAVITY_M_S2)  # Rᵀ·(0, 0, g)
    acc: list[tuple[float, float, float]] = []
    gyro: list[tuple[float, float, float]] = []
    for _ in range(n):
        s = sensor.read(up[0], up[1], up[2], 0.0, 0.0, 0.0, dt_s)
        acc.append(_apply(m, s[0], s[1], s[2]))
        gyro.append(_apply(m, s[3], s[4], s[5]))
    cal = calibrate_from_rest(acc, gyro)
    return dataclasses.replace(
        cfg.calibration,
        gyro_bias_rad_s=cal.gyro_bias_rad_s,
        init_roll_deg=math.degrees(cal.init_roll_rad),
        init_pitch_deg=math.degrees(cal.init_pitch_rad),
    )


def _apply(m: tuple[float, ...], x: float, y: float, z: float) -> tuple[float, float, float]:
    """Row-major 3×3 m times (x, y, z)."""
    return (
        m[0] * x + m[1] * y + m[2] * z,
        m[3] * x + m[4] * y + m[5] * z,
        m[6] * x + m[7] * y + m[8] * z,
    )


def _apply_t(m: tuple[float, ...], x: float, y: float, z: float) -> tuple[float, float, float]:
    """Transpose of row-major 3×3 m times (x, y, z)."""
    return (
        m[0] * x + m[3] * y + m[6] * z,
        m[1] * x + m[4] * y + m[7] * z,
        m[2] * x + m[5] * y + m[8] * z,
    )


def simulate(
    cfg: Config,
    scenario: str,
    duration_s: float | None = None,
    seed: int | None = None,
    log_path: Path | None = None,
    progress: bool = False,
    estimator: str | None = None,
    oracle: bool = False,
    faults: FaultPlan | None = None,
) -> SimResult:
    """Run one scenario on the kinematic plant; returns the result with all signals.

    ``seed`` defaults to ``cfg.plant.seed``; ``log_path`` streams log.csv while running;
    ``progress`` shows a tqdm bar on stderr; ``estimator`` overrides the controller's.
    ``oracle``: the controller reads the true base motion instead of the IMU (perfect
    knowledge, the yardstick every estimator is measured against).
    ``faults``: a fault plan (analysis/faults.py) that wraps the sensor and motors, stalls
    the loop for whole ticks and adds a ``fault_active`` column; None for a clean run.
    """
    duration = scenario_duration(cfg, scenario, duration_s)
    seed = cfg.plant.seed if seed is None else seed
    if seed < 0:
        raise ConfigError("--seed", seed, "must be >= 0")
    dt = 1.0 / cfg.controller.rate_hz
    motion = make_base_motion(scenario, cfg.scenario, duration, dt, seed * 10 + _SCENARIO_STREAM)
    n = motion.time_s.size

    geometry = cfg.geometry.to_geometry()
    # One PWM generator drives all three servos, so they share the frame phase (one seed).
    inner_motors = tuple(make_motor(cfg.motor, seed * 10 + _MOTOR_STREAM) for _ in range(3))
    is_dc = bool(inner_motors[0].command_is_voltage)
    # The DC motors' encoders feed the PIDs; hobby servos report nothing back.
    encoders = tuple(m for m in inner_motors if isinstance(m, DcMotor)) if is_dc else None
    voltage_limit = float(cfg.motor.dc_supply_v) if is_dc else None
    sensor: Any = Mpu6050Model(params_from_config(cfg.sensor, seed * 10 + _SENSOR_STREAM))
    motors: tuple[Any, ...] = inner_motors
    if faults is not None:
        if cfg.base_imu.enabled or oracle:
            raise ConfigError(
                "base_imu.enabled", True, "fault runs cover the single platform IMU only"
            )
        sensor, motors = faults.wrap(sensor, motors)
    if cfg.plant.calibrate_s > 0.0:
        cfg = dataclasses.replace(cfg, calibration=rest_calibration(sensor, cfg, dt))
    base_sensor = None
    base_cal = None
    mount: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    if cfg.base_imu.enabled:
        r, p_, y = (math.radians(a) for a in cfg.base_imu.mounting_deg)
        mount = tuple(v for row in rotation_from_euler(r, p_, y) for v in row)
        base_params = params_from_config(
            dataclasses.replace(cfg.sensor, error_source=cfg.base_imu.error_source),
            seed * 10 + _BASE_SENSOR_STREAM,
        )
        base_sensor = Mpu6050Model(base_params)
        if cfg.plant.calibrate_s > 0.0:
            base_cal = rest_calibration(base_sensor, cfg, dt, mount)
    step = control_step_from_config(cfg, voltage_limit, estimator, base_cal)
    plant = make_plant(cfg, geometry, motors, scenario)
    speed_ref = max(float(getattr(inner_motors[0], "no_load_speed_rad_s", 6.0)), 1e-6)

    # Plain Python lists per tick; numpy only at the end.
    t_list = motion.time_s.tolist()
    br, bp = motion.roll.tolist(), motion.pitch.tolist()
    brr, bpr = motion.roll_rate.tolist(), motion.pitch_rate.tolist()
    bra, bpa = motion.roll_acc.tolist(), motion.pitch_acc.tolist()
    acc = motion.accel_m_s2.tolist()
    plant.reset(br[0], bp[0])
    columns = LOG_COLUMNS if faults is None else (*LOG_COLUMNS, faults.column)
    cols: list[list[float]] = [[0.0] * n for _ in columns]
    log = CsvLog(log_path, columns) if log_path is not None else None
    skip = 0  # ticks the loop still stalls (fault runs only)
    pending_dt = 0.0  # time since the last executed control step
    skipped_ticks = 0
    cmd: tuple[float, ...] = step.commands
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=round(duration, 3),
            unit="sim s",
            file=None,
            leave=False,
            bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]",
        )
    wall0 = time.perf_counter()
    next_ui = wall0 + 0.2
    try:
        for k in range(n):
            if faults is not None:
                faults.now_s = t_list[k]
            f = plant.specific_force
            w = plant.body_rate
            # The sensor samples whether or not the loop reads it (its DLPF runs on).
            sample = sensor.read(f[0], f[1], f[2], w[0], w[1], w[2], dt)
            pending_dt += dt
            meas = None
            if encoders is not None:
                meas = (
                    encoders[0].encoder_angle_rad,
                    encoders[1].encoder_angle_rad,
                    encoders[2].encoder_angle_rad,
                )
            if skip > 0:  # the loop is stalled (a fault run's overrun): the plant runs on
                skip -= 1
                skipped_ticks += 1
            elif oracle:
                cmd = step.step_with_base(
                    br[k],
                    bp[k],
                    brr[k],
                    bpr[k],
                    plant.platform_roll,
                    plant.platform_pitch,
                    meas,
                    dt,
                    bra[k],
                    bpa[k],
                )
                pending_dt = 0.0
            elif base_sensor is not None:
                # The base IMU at the base origin: gravity and the base's own acceleration in
                # the base frame; body rate from the ZYX Euler rates (no base yaw).
                crb, srb = math.cos(br[k]), math.sin(br[k])
                cpb, spb = math.cos(bp[k]), math.sin(bp[k])
                a_w = acc[k]
                awz = a_w[2] + GRAVITY_M_S2
                # f_B = R_bᵀ·(a_W + g·z) with R_b = Ry(θ)·Rx(φ)
                fx = cpb * a_w[0] - spb * awz
                t1 = spb * a_w[0] + cpb * awz
                fy = crb * a_w[1] + srb * t1
                fz = -srb * a_w[1] + crb * t1
                fs = _apply_t(mount, fx, fy, fz)
                ws = _apply_t(mount, brr[k], crb * bpr[k], -srb * bpr[k])
                bs = base_sensor.read(fs[0], fs[1], fs[2], ws[0], ws[1], ws[2], dt)
                cmd = step.step_two_imus(
                    sample[0],
                    sample[1],
                    sample[2],
                    sample[3],
                    sample[4],
                    sample[5],
                    bs[0],
                    bs[1],
                    bs[2],
                    bs[3],
                    bs[4],
                    bs[5],
                    meas,
                    dt,
                )
                pending_dt = 0.0
            else:
                cmd = step.step(
                    sample[0],
                    sample[1],
                    sample[2],
                    sample[3],
                    sample[4],
                    sample[5],
                    meas,
                    pending_dt,
                )
                pending_dt = 0.0
                if faults is not None:
                    skip = faults.stall_ticks(t_list[k], dt)
            sp = step.setpoints
            ma = plant.motor_angles
            row: tuple[float, ...] = (
                t_list[k],
                br[k],
                bp[k],
                plant.platform_roll,
                plant.platform_pitch,
                step.est_roll,
                step.est_pitch,
                sp[0],
                sp[1],
                sp[2],
                ma[0],
                ma[1],
                ma[2],
                float(step.flags),
                cmd[0] if is_dc else 0.0,
                cmd[1] if is_dc else 0.0,
                cmd[2] if is_dc else 0.0,
                step.cmd_roll,
                step.cmd_pitch,
                step.base_roll,
                step.base_pitch,
                inner_motors[0].last_torque_nm,
                inner_motors[1].last_torque_nm,
                inner_motors[2].last_torque_nm,
            )
            if faults is not None:
                row = (*row, 1.0 if faults.active(t_list[k]) else 0.0)
            for c, v in enumerate(row):
                cols[c][k] = v
            if log is not None:
                log.row(row)
            if k + 1 < n:
                plant.advance(
                    cmd, dt, br[k + 1], bp[k + 1], (acc[k + 1][0], acc[k + 1][1], acc[k + 1][2])
                )
                act = (
                    abs(inner_motors[0].speed_rad_s)
                    + abs(inner_motors[1].speed_rad_s)
                    + abs(inner_motors[2].speed_rad_s)
                ) / (3.0 * speed_ref)
                sensor.set_activity(act)
            if bar is not None and (k & 255) == 0:
                now = time.perf_counter()
                if now >= next_ui:
                    bar.n = round(t_list[k], 3)
                    bar.refresh()
                    next_ui = now + 0.2
    finally:
        if log is not None:
            log.close()
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    signals = {name: np.asarray(cols[c]) for c, name in enumerate(columns)}
    info: dict[str, object] = {
        "duration_s": float(t_list[-1]),
        "control_rate_hz": cfg.controller.rate_hz,
        "seed": seed,
        "plant": cfg.plant.model,
        "motor_model": cfg.motor.model,
        "estimator": estimator or cfg.controller.estimator,
        "levelling": cfg.controller.levelling,
        "controller_input": (
            "oracle (true base motion)"
            if oracle
            else ("platform + base IMU" if base_sensor is not None else "platform IMU")
        ),
        "ticks": n,
        "wall_s": wall,
        "real_time_factor": float(t_list[-1]) / wall if wall > 0 else math.inf,
        "saturated_ticks": int(sum(1 for v in cols[13] if int(v) & control_flags.SATURATED)),
    }
    if faults is not None:
        info["skipped_ticks"] = skipped_ticks
        info.update(faults.summary())
    return SimResult(scenario, motion.time_s, signals, info)
