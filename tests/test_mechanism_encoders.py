"""The DC path's mechanism tilt from the encoders (control/mechanism.py ``from_encoders``):
one linearised FK step around the commanded pose, with a Jacobian refreshed over four ticks.
"""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from stewart_balance.control.mechanism import (
    JACOBIAN_PROBES,
    JACOBIAN_REFRESH_TICKS,
    MechanismEstimate,
    inverse_leg_jacobian,
)
from stewart_balance.kinematics.geometry import Geometry
from stewart_balance.kinematics.ik import motor_angles_and_yaw

GEOM = Geometry()
tilt = st.floats(-0.12, 0.12)  # rad, well inside the default workspace


def _setpoints(roll: float, pitch: float) -> tuple[float, float, float]:
    t0, t1, t2, _ = motor_angles_and_yaw(GEOM, roll, pitch, 0.0)
    return t0, t1, t2


@settings(max_examples=60, deadline=None)
@given(tilt, tilt, tilt, tilt)
def test_the_staged_refresh_is_the_jacobian_of_the_pose_it_began_at(
    r0: float, p0: float, r1: float, p1: float
) -> None:
    """The four probes of a refresh come one per tick while the command moves on; the J⁻¹
    they give equals (bit for bit) the one taken at once at the pose of the first probe,
    and until then the previous J⁻¹ stays in use."""
    mech = MechanismEstimate(GEOM)
    angles = _setpoints(r0, p0)
    mech.from_encoders(angles, angles, r0, p0, 0.0)  # the first J⁻¹: all at once
    first = mech._jinv
    assert first == inverse_leg_jacobian(GEOM, r0, p0, 0.0)
    start = JACOBIAN_REFRESH_TICKS - JACOBIAN_PROBES  # the age the refresh begins at
    pose_at_start = None
    for tick in range(1, JACOBIAN_REFRESH_TICKS):
        f = tick / JACOBIAN_REFRESH_TICKS
        r, p = r0 + f * (r1 - r0), p0 + f * (p1 - p0)  # the command moves every tick
        if tick == start:
            pose_at_start = (r, p)
        angles = _setpoints(r, p)
        mech.from_encoders(angles, angles, r, p, 0.0)
        if tick < start + JACOBIAN_PROBES - 1:
            assert mech._jinv is first
    assert pose_at_start is not None
    assert mech._jinv == inverse_leg_jacobian(GEOM, *pose_at_start, 0.0)
    assert mech._jinv_age == 0  # the next period starts


@settings(max_examples=80, deadline=None)
@given(tilt, tilt, st.floats(-1.0, 1.0), st.floats(0.0, 2.0 * math.pi))
def test_the_linearised_fk_recovers_the_true_tilt(
    roll: float, pitch: float, size: float, direction: float
) -> None:
    """Encoders at the exact IK of a true tilt up to 0.01 rad off the command: the estimate
    keeps less than 5 % of that tracking error (the linearisation's error is second order,
    about 1e-4 rad at 0.01 rad off; the difference step's truncation about 1e-5 rad)."""
    off = 0.01 * size
    true_r = roll + off * math.cos(direction)
    true_p = pitch + off * math.sin(direction)
    mech = MechanismEstimate(GEOM)
    mech.from_encoders(_setpoints(true_r, true_p), _setpoints(roll, pitch), roll, pitch, 0.0)
    err = math.hypot(mech.roll - true_r, mech.pitch - true_p)
    assert err <= 0.05 * abs(off) + 1e-12  # rad


def test_a_pose_at_the_reach_limit_still_gets_its_jacobian() -> None:
    """Each difference step points towards home, so the last reachable tilt along a
    direction has a J⁻¹ (a step outwards would leave the workspace)."""
    lo, hi = 0.0, 1.0
    for _ in range(50):  # bisect the largest reachable roll
        mid = 0.5 * (lo + hi)
        try:
            motor_angles_and_yaw(GEOM, mid, 0.0, 0.0)
            lo = mid
        except ValueError:
            hi = mid
    assert inverse_leg_jacobian(GEOM, lo, 0.0, 0.0) is not None
