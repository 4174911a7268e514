"""The outputs of ``stewart-balance identify``: recording.csv, identification.json and the
``servo_model.toml`` snippet (analysis/servo_identify.py computes what they hold)."""

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stewart_balance.analysis.servo_identify import CrankData
from stewart_balance.runtime.identify import Recording


def snippet(report: dict[str, Any]) -> str:
    """The ``[controller] servo_model_*`` settings of the combined fit, as TOML."""
    s = report["servo"]
    fx = report["fixed"]
    lines = [
        "# Identified by `stewart-balance identify` (docs/identification.md): paste into the",
        "# [controller] table of your config and set servo_latch_model = true to use them.",
        "[controller]",
        f"servo_model_speed_s_per_60deg = {s['speed_s_per_60deg']['value']:.6g}",
        f"servo_model_stall_torque_kgf_cm = {fx['stall_torque_kgf_cm']:.6g}"
        "  # kept: not identifiable without a load",
        f"servo_model_dead_band_deg = {s['dead_band_deg']['value']:.6g}",
        f"servo_model_proportional_band_deg = {s['proportional_band_deg']['value']:.6g}",
        f"servo_model_inertia_kgm2 = {s['inertia_kgm2']['value']:.6g}",
        f"servo_model_viscous_nms_rad = {fx['viscous_nms_rad']:.6g}"
        "  # kept: the model has no term in it",
        f"servo_model_coulomb_nm = {s['coulomb_nm']['value']:.6g}",
    ]
    loads = report.get("load_nm")
    if loads is not None and any(v is not None for v in loads):
        # fitted with --payload: N·m per leg, positive towards positive motor angle
        cells = ", ".join("0.0" if v is None else f"{v:.6g}" for v in loads)
        missing = [str(i) for i, v in enumerate(loads) if v is None]
        note = f"  # crank {', '.join(missing)} not identified: 0" if missing else ""
        lines.append(f"servo_model_load_nm = [{cells}]{note}")
    lines.append("")
    return "\n".join(lines)


def tuned_snippet(report: dict[str, Any]) -> str:
    """:func:`snippet` followed, in the same ``[controller]`` table, by the latch model
    switched on and the prediction retuned for the identified servo (``report["tuning"]``
    from ``identify --tune``): one table, so it pastes and loads in one piece, and the
    two parts, which belong together, cannot be taken apart by accident."""
    from stewart_balance.analysis.latch_tuning import SETTINGS

    tuning = report["tuning"]
    start = tuning["identified"]
    tuned = tuning["tuned"]
    lines = [
        "# Retuned in simulation with the identified servo as the plant",
        f"# (`identify --tune`, {tuning['evaluations']} evaluations; docs/identification.md"
        ' "Retuning"):',
        f"# vehicle {start['vehicle_percent']:.2f} % -> {tuned['vehicle_percent']:.2f} %, "
        f"step settling {start['step_settling_s']:.2f} s -> {tuned['step_settling_s']:.2f} s "
        "(configured -> retuned).",
        "servo_latch_model = true",
        *(f"{name} = {tuned['settings'][name]:.6g}" for name in SETTINGS),
        "",
    ]
    return snippet(report) + "\n".join(lines)


def write_tuning(out: Path, report: dict[str, Any]) -> dict[str, str]:
    """identification.json and servo_model.toml in folder ``out`` again, with the tuning
    (``report["tuning"]``): written after the tuning, so an interrupted one leaves the
    identification's own outputs; returns their paths by kind."""
    paths = {"report": out / "identification.json", "snippet": out / "servo_model.toml"}
    text = json.dumps(json_safe(report), indent=2, allow_nan=False)
    paths["report"].write_text(text + "\n", "utf-8")
    paths["snippet"].write_text(tuned_snippet(report), "utf-8")
    return {k: str(v) for k, v in paths.items()}


RECORDING_COLUMNS = (
    "time_s",
    "acc_x_m_s2",
    "acc_y_m_s2",
    "acc_z_m_s2",
    "gyro_x_rad_s",
    "gyro_y_rad_s",
    "gyro_z_rad_s",
    "motor_cmd_rad_0",
    "motor_cmd_rad_1",
    "motor_cmd_rad_2",
    "active_crank",
    "crank_angle_rad",
    "fitted_crank_angle_rad",
)
TRUTH_COLUMNS = ("motor_angle_rad_0", "motor_angle_rad_1", "motor_angle_rad_2")


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float as None (JSON null: not determined)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def recording_table(rec: Recording, datas: Sequence[CrankData], report: dict[str, Any]) -> Any:
    """The recording as one array, columns RECORDING_COLUMNS (+ TRUTH_COLUMNS in a dry
    run): per sample the IMU, the commands written by then (rad, as the counts stand
    for them), the crank that moves in that part (−1: none) with its angle from the gyro
    and the fitted model's (rad, absolute: home + start offset + change)."""
    t = np.asarray(rec.sample_time_s)
    n = len(t)
    wt = np.array([c[0] for c in rec.commands])
    k = np.searchsorted(wt, t, side="right") - 1
    cmds = np.array([c[1:] for c in rec.commands])[np.maximum(k, 0)]
    cols = [t[:, None], np.asarray(rec.samples), cmds]
    active = np.full(n, -1.0)
    meas = np.full(n, np.nan)
    fit = np.full(n, np.nan)
    for cd, f in zip(datas, report["cranks"], strict=True):
        start = rec.home_rad + math.radians(f["parameters"]["start_offset_deg"])
        active[cd.index] = cd.crank
        meas[cd.index] = start + cd.angle
        fit[cd.index] = start + cd.fitted
    cols += [active[:, None], meas[:, None], fit[:, None]]
    if rec.truth:
        cols.append(np.asarray(rec.truth))
    return np.hstack(cols)


def write_outputs(
    out: Path, rec: Recording, datas: Sequence[CrankData], report: dict[str, Any]
) -> dict[str, str]:
    """recording.csv, identification.json, servo_model.toml into folder ``out``; returns
    their paths by kind."""
    table = recording_table(rec, datas, report)
    header = RECORDING_COLUMNS + (TRUTH_COLUMNS if rec.truth else ())
    paths = {
        "recording": out / "recording.csv",
        "report": out / "identification.json",
        "snippet": out / "servo_model.toml",
    }
    np.savetxt(
        paths["recording"], table, delimiter=",", header=",".join(header), comments="", fmt="%.9g"
    )
    text = json.dumps(json_safe(report), indent=2, allow_nan=False)
    paths["report"].write_text(text + "\n", "utf-8")
    paths["snippet"].write_text(snippet(report), "utf-8")
    return {k: str(v) for k, v in paths.items()}
