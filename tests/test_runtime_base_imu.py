"""The base IMU on the hardware runtime (issue 9): a second MPU-6050 at 0x69 on the same
bus, read by the same driver, the two-IMU control step, and its fallback.

Everything runs on the emulated rig with a simulated clock (no test sleeps).  Figures
(seed 3, `vehicle`, 10 s, metrics after 2 s), from the test run: single platform IMU
about 0.43° platform tilt RMS, with the base IMU about 0.11° (base 4.2° RMS); the
simulator on the same seed: 0.16° with the base IMU (with noise the two differ by the
random start of their gravity filters, see the agreement test).
"""

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stewart_balance.cli.main import main
from stewart_balance.config import Config, load_config
from stewart_balance.control.flags import BASE_IMU_FALLBACK
from stewart_balance.errors import ConfigError
from stewart_balance.runtime.emulated import EmulatedWorld, SimClock
from stewart_balance.runtime.failsafe import (
    BASE_IN_USE,
    BASE_LOST,
    BASE_RECOVERING,
    FAULT_KINDS,
    BaseImuMonitor,
    Failsafe,
)
from stewart_balance.runtime.loop import BASE_STATE_CODES, FAULT_CODES, STATE_CODES, RealTimeLoop
from stewart_balance.runtime.mpu6050 import Mpu6050
from stewart_balance.runtime.session import (
    calibrate_session,
    dry_run_world,
    load_base_calibration,
    run_session,
)
from stewart_balance.sensors import mpu6050_spec as spec
from stewart_balance.sim.simulator import simulate

G = 9.80665  # m/s², standard gravity (the plant's)
SEED = 3
VEHICLE_S = 10.0


def config(base: bool, **base_imu: object) -> Config:
    cfg = Config()
    cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, calibrate_s=0.5))
    return dataclasses.replace(
        cfg,
        base_imu=dataclasses.replace(cfg.base_imu, enabled=base, **base_imu),  # type: ignore[arg-type]
    )


def read_log(path: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.asarray(data[name]) for name in data.dtype.names or ()}


def dry(
    tmp_path: Path,
    cfg: Config,
    scenario: str,
    duration_s: float,
    on_tick: Callable[[RealTimeLoop], None] | None = None,
    prepare: Callable[[EmulatedWorld], None] | None = None,
) -> tuple[dict[str, object], dict[str, np.ndarray], EmulatedWorld]:
    world, clock = dry_run_world(cfg, scenario, duration_s, SEED)
    if prepare is not None:
        prepare(world)
    summary = run_session(
        cfg, tmp_path, True, duration_s, scenario, SEED, on_tick, False, world, clock
    )
    return summary, read_log(tmp_path / "log.csv"), world


@pytest.fixture(scope="module")
def vehicle_runs(
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[str, tuple[dict[str, object], dict[str, np.ndarray]]]:
    out = {}
    for name, base in (("single", False), ("base", True)):
        s, log, _ = dry(tmp_path_factory.mktemp(name), config(base), "vehicle", VEHICLE_S)
        out[name] = (s, log)
    return out


def test_base_imu_levels_vehicle_better_than_the_platform_imu_alone(
    vehicle_runs: dict[str, tuple[dict[str, object], dict[str, np.ndarray]]],
) -> None:
    single, _ = vehicle_runs["single"]
    base, log = vehicle_runs["base"]
    assert single["base_tilt_rms_deg"] == base["base_tilt_rms_deg"]  # same seed, same base
    r_single = float(single["platform_tilt_rms_deg"])  # type: ignore[arg-type]
    r_base = float(base["platform_tilt_rms_deg"])  # type: ignore[arg-type]
    print(f"vehicle dry run: platform tilt RMS {r_single:.3f}° single IMU, {r_base:.3f}° two IMUs")
    # The reference study: single IMU about -19 dB, feed-forward of the measured base
    # clearly better; the simulator gives 0.44° vs 0.16° on this seed: ask for at least 25 %
    # less tilt, far beyond the seed-to-seed spread of either figure.
    assert r_base < 0.75 * r_single
    b = base["base_imu"]
    assert isinstance(b, dict)
    assert b["state"] == BASE_IN_USE and b["fallback_ticks"] == 0
    assert b["two_imu_ticks"] == 5000  # every RUN tick of 10 s at 500 Hz used both IMUs
    assert base["faults"] == {}
    assert np.all(log["base_state"] == BASE_STATE_CODES[BASE_IN_USE])
    running = log["state"] == STATE_CODES["run"]
    assert not np.any(log["flags"][running].astype(int) & BASE_IMU_FALLBACK)


def test_dry_run_agrees_with_the_simulator_with_two_imus(tmp_path: Path) -> None:
    """The simulator runs the same step on the same seeded base; the dry run adds register
    quantisation, 12-bit PWM steps and I2C timing, so the figures agree to about 20 %.

    Both with noise-free sensors (their seeded offsets, scale and cross-axis errors kept):
    with noise, each gravity filter starts from one noisy accelerometer sample (about 0.2°
    at DLPF_CFG 3, decaying with its 3 s time constant), and the two runs draw different
    noise, so on one seed their figures differ by a factor 0.7-1.7 (seeds 1-5 measured);
    without it they agree to 7-8 % (seeds 3, 4)."""
    cfg = config(True)
    quiet = dataclasses.replace(
        cfg.sensor,
        accel_noise_density_ug_rthz=0.0,
        gyro_noise_density_dps_rthz=0.0,
        gyro_bias_random_walk_dps_rts=0.0,
        vibration_enabled=False,
    )
    cfg = dataclasses.replace(cfg, sensor=quiet)
    res = simulate(cfg, "vehicle", VEHICLE_S, SEED)
    sim = float(res.metrics(cfg.scenario.metrics_start_s, None)["platform_tilt_rms_deg"])  # type: ignore[arg-type]
    summary, _, _ = dry(tmp_path, cfg, "vehicle", VEHICLE_S)
    dry_rms = float(summary["platform_tilt_rms_deg"])  # type: ignore[arg-type]
    assert abs(dry_rms - sim) < 0.2 * sim  # deg


def test_emulated_base_imu_reads_the_base_through_its_mounting(tmp_path: Path) -> None:
    """After the `step` the base holds 10° of tilt: an ideal base IMU mounted with 90° of
    yaw reads R_mountᵀ·R_baseᵀ·(0, 0, g), computed here with scipy's rotations."""
    cfg = config(True, mounting_deg=(0.0, 0.0, 90.0), error_source="ideal")
    s = cfg.sensor
    quiet = dataclasses.replace(
        s,
        accel_noise_density_ug_rthz=0.0,
        gyro_noise_density_dps_rthz=0.0,
        gyro_bias_random_walk_dps_rts=0.0,
        vibration_enabled=False,
    )
    cfg = dataclasses.replace(cfg, sensor=quiet)
    clock = SimClock()
    world = EmulatedWorld(cfg, "step", 3.0, SEED, clock)
    assert world.base_mpu is not None
    imu = Mpu6050(world.bus, 0x69, s.accel_range_g, s.gyro_range_dps, s.dlpf_cfg, s.smplrt_div)
    imu.start()
    world.start_motion()
    clock.advance(3.0)
    got = imu.read()
    roll, pitch = world.motion.roll[-1], world.motion.pitch[-1]
    r_base = Rotation.from_euler("ZYX", [0.0, pitch, roll])
    r_mount = Rotation.from_euler("ZYX", [math.pi / 2, 0.0, 0.0])
    want = (r_base * r_mount).inv().apply([0.0, 0.0, G])
    lsb = G / spec.ACCEL_SENSITIVITY_LSB_PER_G[0]
    assert abs(math.degrees(math.acos(math.cos(roll) * math.cos(pitch))) - 10.0) < 1e-6
    for a, w in zip(got[:3], want, strict=True):
        assert abs(a - w) <= lsb  # m/s²: one LSB of quantisation
    for g in got[3:]:
        assert abs(g) <= 2 * imu.gyro_si  # rad/s: the base is still, ideal sensor


def test_nack_on_0x69_falls_back_counted_and_the_platform_still_levels(tmp_path: Path) -> None:
    """The base IMU stops answering from 3 s to 5 s: single-IMU control meanwhile, the
    platform's failsafe never moves, and the base IMU is back in use after recover_s."""

    def inject(loop: RealTimeLoop) -> None:
        t = loop.tick_index / 500.0
        faults = loop.base_imu.bus.faults[0x69]  # type: ignore[union-attr,attr-defined]
        faults.nack = 3.0 <= t < 5.0

    summary, log, _ = dry(tmp_path, config(True), "vehicle", 8.0, inject)
    faults = summary["faults"]
    assert isinstance(faults, dict)
    assert set(faults) == {"base_imu_nack"}  # nothing from the platform IMU or the servos
    # Probed every 0.1 s while lost (the first failure included): 2 s → 20 probes.
    assert abs(faults["base_imu_nack"] - 20) <= 1
    b = summary["base_imu"]
    assert isinstance(b, dict)
    assert b["state"] == BASE_IN_USE
    # Fallback from 3 s until 0.1 s of good samples after 5 s (ticks at 500 Hz, ±2 ticks).
    assert abs(b["fallback_ticks"] - round((2.0 + 0.1) * 500)) <= 2
    assert summary["failsafe_transitions"] == 0
    running = log["state"] == STATE_CODES["run"]
    assert np.all(running | (log["state"] == STATE_CODES["stopping"]))
    t = log["time_s"]
    lost = (t >= 3.0 + 0.01) & (t < 5.0)
    assert np.all(log["flags"][lost].astype(int) & BASE_IMU_FALLBACK)
    assert np.all(log["base_state"][lost] != BASE_STATE_CODES[BASE_IN_USE])
    assert np.all(np.isfinite(log["motor_cmd_rad_0"]))
    # Still levelling during the gap: the single-IMU controller keeps about 0.45° RMS on
    # this base (4.2° RMS); 1° RMS would mean the fallback did not work.
    tilt = np.degrees(
        np.arccos(np.cos(log["platform_roll_rad"][lost]) * np.cos(log["platform_pitch_rad"][lost]))
    )
    assert float(np.sqrt(np.mean(tilt**2))) < 1.0
    assert float(summary["platform_tilt_rms_deg"]) < 0.75 * float(summary["base_tilt_rms_deg"])  # type: ignore[arg-type]


def test_absent_base_imu_runs_single_imu(tmp_path: Path) -> None:
    """No device at 0x69 at all: the run starts anyway, on the platform IMU alone."""

    def unplug(world: EmulatedWorld) -> None:
        del world.bus.devices[0x69]

    summary, _, _ = dry(tmp_path, config(True), "level-hold", 2.0, prepare=unplug)
    faults = summary["faults"]
    assert isinstance(faults, dict)
    assert set(faults) == {"base_imu_absent"}  # start() says absent; later probes too
    b = summary["base_imu"]
    assert isinstance(b, dict)
    assert b["two_imu_ticks"] == 0 and b["fallback_ticks"] == 1000
    assert b["calibrated"] is False
    assert summary["final_state"] == "completed"
    assert float(summary["final_platform_tilt_deg"]) < 0.5  # type: ignore[arg-type]


def test_timing_out_base_imu_costs_one_late_tick_per_probe(tmp_path: Path) -> None:
    def inject(loop: RealTimeLoop) -> None:
        faults = loop.base_imu.bus.faults[0x69]  # type: ignore[union-attr,attr-defined]
        faults.timeout = loop.tick_index >= 500

    summary, _, _ = dry(tmp_path, config(True), "level-hold", 3.0, inject)
    faults = summary["faults"]
    assert isinstance(faults, dict)
    assert set(faults) == {"base_imu_timeout"}  # the platform never sees an overrun fault
    n = faults["base_imu_timeout"]
    assert abs(n - 20) <= 1  # 2 s of probes every 0.1 s
    # A 10 ms timeout makes its tick late; nothing else is.
    assert summary["overruns"] == n


def test_garbage_and_stuck_base_imu_never_reach_the_step(tmp_path: Path) -> None:
    def inject(loop: RealTimeLoop) -> None:
        faults = loop.base_imu.bus.faults[0x69]  # type: ignore[union-attr,attr-defined]
        t = loop.tick_index / 500.0
        faults.garbage = 1.0 <= t < 2.0
        faults.stuck = 2.5 <= t < 3.5

    summary, log, _ = dry(tmp_path, config(True), "sine", 4.5, inject)
    faults = summary["faults"]
    assert isinstance(faults, dict)
    assert set(faults) <= {"base_imu_garbage", "base_imu_implausible", "base_imu_stuck"}
    assert faults.get("base_imu_stuck", 0) >= 1
    assert faults.get("base_imu_garbage", 0) + faults.get("base_imu_implausible", 0) >= 1
    for c in ("motor_cmd_rad_0", "motor_cmd_rad_1", "motor_cmd_rad_2"):
        assert np.all(np.isfinite(log[c]))
    used = log["base_state"] == BASE_STATE_CODES[BASE_IN_USE]
    t = log["time_s"]
    assert not np.any(used & (t >= 1.0 + 0.004) & (t < 2.0))  # garbage: never used
    assert summary["base_imu"]["state"] == BASE_IN_USE  # type: ignore[index]


def test_base_imu_address_must_be_its_own() -> None:
    for addr in (0x68, 0x40, 0x70):
        with pytest.raises(ConfigError, match=r"base_imu\.i2c_address"):
            EmulatedWorld(config(True, i2c_address=addr), "level-hold", 1.0, 0, SimClock())


def test_calibrate_hardware_calibrates_both_imus() -> None:
    """The base IMU's gyro bias, rotated into the base frame by its mounting, is its sensor
    model's zero-rate offset (to the noise of a 1 s mean: 0.005 °/s/√Hz → 1e-4 rad/s)."""
    cfg = config(True, mounting_deg=(0.0, 0.0, 90.0))
    world, clock = dry_run_world(cfg, "level-hold", 1.0, SEED)
    report = calibrate_session(cfg, True, 1.0, "offsets", world, clock)
    assert world.base_sensor is not None
    off = world.base_sensor.params.gyro_offset_rad_s  # sensor axes
    want = Rotation.from_euler("ZYX", [math.pi / 2, 0.0, 0.0]).apply(off)  # base frame
    got = report["base_imu_calibration"]["gyro_bias_rad_s"]
    for g, w in zip(got, want, strict=True):
        assert abs(g - w) < 5e-4  # rad/s: 5 σ of the mean, plus the 1-LSB quantisation
    assert report["base_imu"]["failed_reads"] == 0
    # The platform's own calibration is untouched by the second IMU.
    assert report["calibration"]["gyro_bias_rad_s"] != got


def test_base_calibration_file_round_trip(tmp_path: Path) -> None:
    rep = {
        "base_imu_calibration": {
            "init_roll_deg": 1.5,
            "init_pitch_deg": -0.5,
            "gyro_bias_rad_s": [0.01, -0.02, 0.003],
        }
    }
    j = tmp_path / "cal.json"
    j.write_text(json.dumps(rep), encoding="utf-8")
    cal = load_base_calibration(j)
    assert cal.init_roll_deg == 1.5 and cal.gyro_bias_rad_s == (0.01, -0.02, 0.003)
    t = tmp_path / "cal.toml"
    t.write_text("[base_imu_calibration]\ninit_pitch_deg = 2.0\n", encoding="utf-8")
    assert load_base_calibration(t).init_pitch_deg == 2.0
    t.write_text("[base_imu_calibration]\ninit_pitch_deg = 200.0\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="init_pitch_deg"):
        load_base_calibration(t)
    t.write_text("[other]\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="base_imu_calibration"):
        load_base_calibration(t)


def test_run_cli_base_imu(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r"
    rc = main(
        ["run", "--dry-run", "--base-imu", "--duration-s", "0.5", "--output", str(out), "--json"]
    )
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["base_imu"]["state"] == BASE_IN_USE and s["base_imu"]["address"] == 0x69
    assert "base_imu_calibration" in s
    rc = main(["run", "--dry-run", "--base-calibration", "x.json", "--output", str(out)])
    assert rc == 2
    assert "only with --base-imu" in capsys.readouterr().err


def test_every_base_fault_kind_has_a_log_code() -> None:
    judged = {"nack", "timeout", "garbage", "absent", "nan", "implausible", "stuck"}
    assert judged <= set(FAULT_KINDS) and judged <= set(FAULT_CODES)


def test_base_monitor_state_machine() -> None:
    m = BaseImuMonitor(Failsafe(), retry_s=0.1, recover_s=0.01)
    assert m.due(0.0) and m.update(None, 0.0)
    assert not m.update("nack", 0.002) and m.state == BASE_LOST
    assert not m.due(0.05) and m.due(0.103)
    assert not m.update(None, 0.103) and m.state == BASE_RECOVERING
    assert m.due(0.105)  # recovering: read every tick
    assert not m.update(None, 0.109)
    assert m.update(None, 0.113) and m.state == BASE_IN_USE  # 10 ms of good samples
    assert m.counts["base_imu_nack"] == 1
    assert not m.update("garbage", 0.2) and m.needs_start  # wake a reset chip at the probe
    assert [s for _, _, s in m.transitions] == [BASE_LOST, BASE_RECOVERING, BASE_IN_USE, BASE_LOST]


def test_calibrate_hardware_base_imu_writes_the_config_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`calibrate --hardware --base-imu --write-config` gives the base IMU its config home:
    the written [base_imu_calibration] equals the report's, and loads back."""
    out = tmp_path / "cal.toml"
    argv = ["calibrate", "--hardware", "--dry-run", "--base-imu", "--duration-s", "1"]
    assert main([*argv, "--write-config", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    cfg = load_config(out)
    want = report["base_imu_calibration"]
    got = cfg.base_imu_calibration
    assert got.gyro_bias_rad_s == tuple(want["gyro_bias_rad_s"])  # the same floats, via TOML
    assert got.init_roll_deg == want["init_roll_deg"]
    assert got.init_pitch_deg == want["init_pitch_deg"]
    assert got.gyro_bias_rad_s != (0.0, 0.0, 0.0)  # the emulated sensor has offsets
    assert main(["calibrate", "--base-imu", "--input", "x.csv", "--write-config", str(out)]) == 2
    assert "only with --hardware" in capsys.readouterr().err
