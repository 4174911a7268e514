"""Servo identification (runtime/identify.py, analysis/servo_identify.py and identify_report.py,
``identify``).

On the emulated rig the servos are actuators/servo.py's ServoMotor with the [motor]
settings; the fit must find those settings back.  One crank per case keeps each test at a
second or two; the full three-crank command runs once (marked slow).
"""

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stewart_balance.analysis.identify_report import snippet
from stewart_balance.analysis.servo_identify import ServoGuess, crank_data, identify
from stewart_balance.cli.main import main
from stewart_balance.config import config_from_mapping
from stewart_balance.errors import ConfigError
from stewart_balance.runtime.identify import IdentifyError, identify_session, step_plan

# Relative tolerances of the recovered parameters on the emulated rig: the latch model's
# one step per 1 ms sample against ServoMotor's 0.25 ms sub-steps with stiction and a
# torque clamp, so not exact; measured errors are 0-5 % (docs/identification.md).
TOL_BAND = 0.03
TOL_SPEED = 0.03
TOL_INERTIA = 0.08
TOL_DEAD_BAND_DEG = 0.05  # absolute, degrees


def _identify(motor: dict[str, Any], seed: int = 1) -> tuple[Any, Any, Any]:
    cfg = config_from_mapping({"motor": motor})
    rec = identify_session(cfg, True, seed=seed, cranks=(0,), handle_signals=False)
    report, datas = identify(
        rec, cfg.geometry.to_geometry(), ServoGuess.from_controller(cfg.controller)
    )
    return cfg, report, datas


def _check(report: dict[str, Any], band_deg: float, inertia: float) -> None:
    p = report["cranks"][0]["parameters"]
    assert p["proportional_band_deg"] == pytest.approx(band_deg, rel=TOL_BAND)
    assert p["speed_s_per_60deg"] == pytest.approx(0.17, rel=TOL_SPEED)
    assert p["inertia_kgm2"] == pytest.approx(inertia, rel=TOL_INERTIA)
    assert abs(p["dead_band_deg"] - 0.45) < TOL_DEAD_BAND_DEG
    assert report["cranks"][0]["residual_rms_deg"] < 0.05  # degrees


def test_recovers_the_default_servo() -> None:
    _, report, _ = _identify({})
    _check(report, 9.0, 2.0e-3)


def test_recovers_a_12_degree_proportional_band() -> None:
    _, report, _ = _identify({"servo_proportional_band_deg": 12.0})
    _check(report, 12.0, 2.0e-3)


def test_recovers_a_1_5x_inertia() -> None:
    _, report, _ = _identify({"servo_inertia_kgm2": 3.0e-3})
    _check(report, 9.0, 3.0e-3)


def test_crank_angle_from_the_gyro_matches_the_true_angle() -> None:
    cfg = config_from_mapping({})
    rec = identify_session(cfg, True, seed=2, cranks=(1,), handle_signals=False)
    cd = crank_data(rec, cfg.geometry.to_geometry(), 1)
    # The gyro lags by the DLPF (cd.t has its 1.9 ms removed) and by half a world step
    # (the emulated plant's body rate is the mean over its 1 ms step): the truth then.
    raw_t = np.asarray(rec.sample_time_s)[cd.index]
    truth = np.interp(cd.t - 0.5e-3, raw_t, cd.truth)
    err = np.degrees(cd.angle + truth[0] - truth)
    # degrees, over the whole 6 s sequence with its 20° moves at 6 rad/s (measured: max
    # 0.055-0.104, RMS 0.021-0.034 on three seeds; the integral drifts ~0.1° by the end)
    assert np.max(np.abs(err)) < 0.15
    assert np.sqrt(np.mean(err**2)) < 0.05


def test_snippet_parses_with_the_config_loader() -> None:
    _, report, _ = _identify({"servo_proportional_band_deg": 12.0})
    data = tomllib.loads(snippet(report))
    cfg = config_from_mapping(data)
    assert cfg.controller.servo_model_proportional_band_deg == pytest.approx(12.0, rel=TOL_BAND)
    assert cfg.controller.servo_model_stall_torque_kgf_cm == 9.4  # kept
    assert set(data["controller"]) == {
        "servo_model_speed_s_per_60deg",
        "servo_model_stall_torque_kgf_cm",
        "servo_model_dead_band_deg",
        "servo_model_proportional_band_deg",
        "servo_model_inertia_kgm2",
        "servo_model_viscous_nms_rad",
        "servo_model_coulomb_nm",
    }


def test_a_step_out_of_the_servo_travel_is_refused() -> None:
    cfg = config_from_mapping({"motor": {"servo_travel_max_deg": 10.0}})
    with pytest.raises(IdentifyError, match="outside the servo travel"):
        identify_session(cfg, True, seed=1, handle_signals=False)


def test_a_step_out_of_the_workspace_is_refused() -> None:
    cfg = config_from_mapping({})
    with pytest.raises(IdentifyError, match="leaves the workspace"):
        identify_session(cfg, True, seed=1, sizes_deg=(70.0,), handle_signals=False)


def test_bad_plans_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="sizes_deg"):
        step_plan((0.0,))
    with pytest.raises(ConfigError, match="cranks"):
        step_plan(cranks=(3,))
    with pytest.raises(ConfigError, match="rest_s"):
        step_plan(rest_s=0.05)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--seed", "-1"], "--seed"),
        (["--dlpf-cfg", "0"], "--dlpf-cfg"),
        (["--config", "/nonexistent/x.toml"], "x.toml"),
    ],
)
def test_bad_arguments_give_a_clean_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], needle: str
) -> None:
    status = main(["identify", "--dry-run", "--output", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("error: ") and needle in err
    assert "Traceback" not in err


def test_output_that_is_a_file_is_a_clean_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["identify", "--dry-run", "--output", str(f)]) == 2
    assert "must be a folder" in capsys.readouterr().err


def test_missing_hardware_is_a_clean_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # no /dev/i2c-N here (or no smbus2): an error line, never a traceback
    status = main(["identify", "--output", str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("error: ")


@pytest.mark.slow
def test_command_writes_every_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["identify", "--dry-run", "--seed", "3", "--output", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["crank"] for c in out["cranks"]] == [0, 1, 2]
    for name in ("recording.csv", "identification.json", "servo_model.toml", "identification.png"):
        assert (tmp_path / name).stat().st_size > 0
    header = (tmp_path / "recording.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == [
        "time_s",
        "acc_x_m_s2",
        "acc_y_m_s2",
        "acc_z_m_s2",
        "gyro_x_rad_s",
        "gyro_y_rad_s",
        "gyro_z_rad_s",
    ]
    band = out["servo"]["proportional_band_deg"]["value"]
    assert band == pytest.approx(9.0, rel=TOL_BAND)
    assert math.isfinite(out["servo"]["inertia_kgm2"]["value"])
