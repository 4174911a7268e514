"""Forward kinematics: three motor angles → the full platform pose.

Each rod stays in its leg plane, so its direction there is one angle α_i (from e_i,
positive up): C_i = (r_b + l1·cos θ_i + l2·cos α_i)·e_i + (l1·sin θ_i + l2·sin α_i)·z.
Newton's method on the three platform-triangle side lengths
F_k(α) = |C_i - C_j|² - |P_i - P_j|² = 0 with the analytic Jacobian finds α; the
pose follows from the three joints.
"""

import math

from stewart_balance.errors import AssemblyError, UnreachablePoseError
from stewart_balance.kinematics.geometry import LIMIT_TOLERANCE_RAD, Geometry

MAX_ITERATIONS = 30
STEP_TOLERANCE_RAD = 1e-13


def pose_from_motor_angles(
    geom: Geometry,
    motor_angles_rad: tuple[float, ...],
    guess_knee_rad: tuple[float, ...] | None = None,
    step_tol_rad: float = STEP_TOLERANCE_RAD,
    check_limits: bool = True,
) -> tuple[tuple[float, float, float, float, float, float], tuple[float, float, float], int]:
    """Exact FK.  Returns ``(pose, knee_angles_rad, iterations)``.

    Newton stops when its step falls below ``step_tol_rad``; convergence is quadratic,
    so the error left after a step of size s is of order s² (a caller that warm-starts
    every tick may pass 1e-8 and still get ~1e-15 rad).  ``check_limits=False`` skips
    the software motor limits (a simulated motor may overshoot them physically).

    pose = (x, y, z, roll, pitch, yaw) in m and rad (z from the base plane);
    knee_angles_rad are the rod directions α_i, which a caller may pass back as
    ``guess_knee_rad`` to warm-start the next call.  Raises UnreachablePoseError for
    angles beyond the motor limits and AssemblyError when no assembly on the home
    branch exists or Newton does not converge.
    """
    for leg in range(3):
        th = motor_angles_rad[leg]
        if not th - th == 0.0:  # inf or NaN (math.isfinite, without a call when compiled)
            raise AssemblyError(f"motor angle of leg {leg} is not finite ({th!r})")
        if not check_limits:
            continue
        if th < geom.motor_min_rad - LIMIT_TOLERANCE_RAD:
            over = geom.motor_min_rad - th
            raise UnreachablePoseError(
                leg, "motor limit", over, "rad", f"{math.degrees(over):.3f}° below the lower limit"
            )
        if th > geom.motor_max_rad + LIMIT_TOLERANCE_RAD:
            over = th - geom.motor_max_rad
            raise UnreachablePoseError(
                leg, "motor limit", over, "rad", f"{math.degrees(over):.3f}° above the upper limit"
            )
    if guess_knee_rad is not None:
        a0, a1, a2 = guess_knee_rad[0], guess_knee_rad[1], guess_knee_rad[2]
    else:
        a0 = a1 = a2 = geom.home_knee_rad
    th0, th1, th2 = motor_angles_rad[0], motor_angles_rad[1], motor_angles_rad[2]
    return pose_from_motor_angles3(geom, th0, th1, th2, a0, a1, a2, step_tol_rad)


def pose_from_motor_angles3(
    geom: Geometry,
    th0: float,
    th1: float,
    th2: float,
    a0: float,
    a1: float,
    a2: float,
    step_tol_rad: float = STEP_TOLERANCE_RAD,
) -> tuple[tuple[float, float, float, float, float, float], tuple[float, float, float], int]:
    """:func:`pose_from_motor_angles` on scalars, warm-started, without the motor limits.

    ``th0..th2``: motor angles (rad); ``a0..a2``: the knee (rod direction) angles to start
    Newton from (rad), e.g. the previous call's; same result and errors otherwise.  The
    simulator's plant calls this every tick: scalars and fixed-size float tuples stay
    unboxed in the compiled build (setup.py), where a variable-length tuple argument does
    not.
    """
    if not (th0 - th0 == 0.0 and th1 - th1 == 0.0 and th2 - th2 == 0.0):
        for leg, th in enumerate((th0, th1, th2)):
            if not th - th == 0.0:
                raise AssemblyError(f"motor angle of leg {leg} is not finite ({th!r})")
    l1, l2, rb = geom.crank_length_m, geom.rod_length_m, geom.base_radius_m
    # Unrolled over the three legs and the three sides (pairs (0, 1), (1, 2), (2, 0)):
    # this runs every tick in the simulator's plant, and scalar locals are several times
    # faster than small lists in CPython (and unboxed when compiled, see setup.py).
    kr0, kr1, kr2 = rb + l1 * math.cos(th0), rb + l1 * math.cos(th1), rb + l1 * math.cos(th2)
    kh0, kh1, kh2 = l1 * math.sin(th0), l1 * math.sin(th1), l1 * math.sin(th2)
    c01, c12, c20 = geom.pair_cos
    d01, d12, d20 = geom.pair_dist2
    iterations = 0
    converged = False
    residual = math.inf
    max_iterations = MAX_ITERATIONS  # a local: compiled, a module constant is a dict lookup
    while iterations < max_iterations:
        iterations += 1
        ca, sa = math.cos(a0), math.sin(a0)
        r0, h0, dr0, dh0 = kr0 + l2 * ca, kh0 + l2 * sa, -l2 * sa, l2 * ca
        ca, sa = math.cos(a1), math.sin(a1)
        r1, h1, dr1, dh1 = kr1 + l2 * ca, kh1 + l2 * sa, -l2 * sa, l2 * ca
        ca, sa = math.cos(a2), math.sin(a2)
        r2, h2, dr2, dh2 = kr2 + l2 * ca, kh2 + l2 * sa, -l2 * sa, l2 * ca
        # F_k = |C_i - C_j|² - |P_i - P_j|² and its two nonzero Jacobian entries per row.
        dz = h0 - h1
        f0 = (r0 * r0 + r1 * r1 - 2.0 * r0 * r1 * c01 + dz * dz) - d01
        j00 = 2.0 * (r0 - r1 * c01) * dr0 + 2.0 * dz * dh0
        j01 = 2.0 * (r1 - r0 * c01) * dr1 - 2.0 * dz * dh1
        dz = h1 - h2
        f1 = (r1 * r1 + r2 * r2 - 2.0 * r1 * r2 * c12 + dz * dz) - d12
        j11 = 2.0 * (r1 - r2 * c12) * dr1 + 2.0 * dz * dh1
        j12 = 2.0 * (r2 - r1 * c12) * dr2 - 2.0 * dz * dh2
        dz = h2 - h0
        f2 = (r2 * r2 + r0 * r0 - 2.0 * r2 * r0 * c20 + dz * dz) - d20
        j22 = 2.0 * (r2 - r0 * c20) * dr2 + 2.0 * dz * dh2
        j20 = 2.0 * (r0 - r2 * c20) * dr0 - 2.0 * dz * dh0
        # Maxima as comparison chains, which is what max() does (replace when greater),
        # without a call: mypyc compiles max() of three or more arguments to a Python call.
        residual = abs(f0)
        if abs(f1) > residual:
            residual = abs(f1)
        if abs(f2) > residual:
            residual = abs(f2)
        s0, s1, s2, solved = _solve3(j00, j01, 0.0, 0.0, j11, j12, j20, 0.0, j22, f0, f1, f2)
        if not solved:
            raise AssemblyError(
                f"motor angles {_fmt((th0, th1, th2))} rad: the leg Jacobian is singular "
                f"after {iterations} iterations (a singular pose; no unique assembly)"
            )
        biggest = abs(s0)
        if abs(s1) > biggest:
            biggest = abs(s1)
        if abs(s2) > biggest:
            biggest = abs(s2)
        a0 -= s0
        a1 -= s1
        a2 -= s2
        if not biggest < 1.0:  # also catches NaN
            # Newton is leaving the basin: no assembly near the guess.
            break
        if biggest < step_tol_rad:
            converged = True
            break
        if biggest < 1e-9 and residual < 1e-18:
            converged = True
            break
    if not converged:
        raise AssemblyError(
            f"motor angles {_fmt((th0, th1, th2))} rad cannot be assembled: the rods cannot "
            f"meet the platform triangle (residual {residual:.3g} m² after {iterations} "
            "Newton iterations)"
        )
    # The three joints C_i, leg by leg (scalars, as above); each leg's knee branch is
    # checked in leg order: the rod must bend the same way relative to the crank as at home.
    home_bend = math.sin(geom.home_knee_rad - geom.home_motor_angle_rad)
    c, s = geom.cos_b, geom.sin_b
    rho = kr0 + l2 * math.cos(a0)
    hh0 = kh0 + l2 * math.sin(a0)
    if math.sin(a0 - th0) * home_bend <= 0.0:
        raise _branch_error((th0, th1, th2), 0)
    c0x, c0y = rho * c[0], rho * s[0]
    rho = kr1 + l2 * math.cos(a1)
    hh1 = kh1 + l2 * math.sin(a1)
    if math.sin(a1 - th1) * home_bend <= 0.0:
        raise _branch_error((th0, th1, th2), 1)
    c1x, c1y = rho * c[1], rho * s[1]
    rho = kr2 + l2 * math.cos(a2)
    hh2 = kh2 + l2 * math.sin(a2)
    if math.sin(a2 - th2) * home_bend <= 0.0:
        raise _branch_error((th0, th1, th2), 2)
    c2x, c2y = rho * c[2], rho * s[2]
    pose = _pose_from_joints(geom, c0x, c0y, hh0, c1x, c1y, hh1, c2x, c2y, hh2)
    return pose, (a0, a1, a2), iterations


def _branch_error(motor_angles_rad: tuple[float, ...], leg: int) -> AssemblyError:
    return AssemblyError(
        f"motor angles {_fmt(motor_angles_rad)} rad: leg {leg} only closes with its knee "
        "bent the other way (not the home assembly branch)"
    )


def _pose_from_joints(
    geom: Geometry,
    c0x: float,
    c0y: float,
    c0z: float,
    c1x: float,
    c1y: float,
    c1z: float,
    c2x: float,
    c2y: float,
    c2z: float,
) -> tuple[float, float, float, float, float, float]:
    """Rigid pose (T, R) with C_i = T + R·P_i for the platform points P_i = r_p·e_i.

    The joints C_i as nine scalars (m): fixed-size float tuples and scalars compile to
    unboxed C values, nested variable-length tuples do not (setup.py).
    """
    P = geom.platform_points
    p0, p1, p2 = P[0], P[1], P[2]
    uw0, uw1, uw2, vw0, vw1, vw2, nw0, nw1, nw2 = _frame(
        c0x, c0y, c0z, c1x, c1y, c1z, c2x, c2y, c2z
    )
    up0, up1, up2, vp0, vp1, vp2, np0, np1, np2 = _frame(
        p0[0], p0[1], p0[2], p1[0], p1[1], p1[2], p2[0], p2[1], p2[2]
    )
    if nw2 <= 0.0:
        raise AssemblyError("the platform would be upside down (normal points below the base)")
    # R = [uw vw nw]·[up vp np]ᵀ; only the seven entries used below.
    r00 = uw0 * up0 + vw0 * vp0 + nw0 * np0
    r01 = uw0 * up1 + vw0 * vp1 + nw0 * np1
    r10 = uw1 * up0 + vw1 * vp0 + nw1 * np0
    r11 = uw1 * up1 + vw1 * vp1 + nw1 * np1
    r20 = uw2 * up0 + vw2 * vp0 + nw2 * np0
    r21 = uw2 * up1 + vw2 * vp1 + nw2 * np1
    r22 = uw2 * up2 + vw2 * vp2 + nw2 * np2
    # T from the centroids, which averages the rounding of the three joints.
    cx = (c0x + c1x + c2x) / 3.0
    cy = (c0y + c1y + c2y) / 3.0
    cz = (c0z + c1z + c2z) / 3.0
    px = (p0[0] + p1[0] + p2[0]) / 3.0
    py = (p0[1] + p1[1] + p2[1]) / 3.0
    x = cx - (r00 * px + r01 * py)
    y = cy - (r10 * px + r11 * py)
    z = cz - (r20 * px + r21 * py)
    s = -r20
    s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
    return x, y, z, math.atan2(r21, r22), math.asin(s), math.atan2(r10, r00)


def _frame(
    p0x: float,
    p0y: float,
    p0z: float,
    p1x: float,
    p1y: float,
    p1z: float,
    p2x: float,
    p2y: float,
    p2z: float,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Orthonormal (u, v, n) of a point triangle P0, P1, P2: u along P0→P1, n its normal
    (CCW up); returned flat as (ux, uy, uz, vx, vy, vz, nx, ny, nz)."""
    ax, ay, az = p1x - p0x, p1y - p0y, p1z - p0z
    bx, by, bz = p2x - p0x, p2y - p0y, p2z - p0z
    na = math.sqrt(ax * ax + ay * ay + az * az)
    ux, uy, uz = ax / na, ay / na, az / na
    nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / nn, ny / nn, nz / nn
    return ux, uy, uz, ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux, nx, ny, nz


def _solve3(
    a00: float,
    a01: float,
    a02: float,
    a10: float,
    a11: float,
    a12: float,
    a20: float,
    a21: float,
    a22: float,
    b0: float,
    b1: float,
    b2: float,
) -> tuple[float, float, float, bool]:
    """Cramer's rule for the 3×3 system A·x = b (row-major a_rc): (x0, x1, x2, True), or
    (0, 0, 0, False) when singular (a flag, not None: a fixed-size float tuple stays
    unboxed when compiled)."""
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    # The largest |a_rc|, as max() finds it (see pose_from_motor_angles3).
    scale = abs(a00)
    if abs(a01) > scale:
        scale = abs(a01)
    if abs(a02) > scale:
        scale = abs(a02)
    if abs(a10) > scale:
        scale = abs(a10)
    if abs(a11) > scale:
        scale = abs(a11)
    if abs(a12) > scale:
        scale = abs(a12)
    if abs(a20) > scale:
        scale = abs(a20)
    if abs(a21) > scale:
        scale = abs(a21)
    if abs(a22) > scale:
        scale = abs(a22)
    if not abs(det) > 1e-14 * scale * scale * scale:
        return 0.0, 0.0, 0.0, False
    x0 = (b0 * c00 + a01 * (a12 * b2 - b1 * a22) + a02 * (b1 * a21 - a11 * b2)) / det
    x1 = (a00 * (b1 * a22 - a12 * b2) + b0 * c01 + a02 * (a10 * b2 - b1 * a20)) / det
    x2 = (a00 * (a11 * b2 - b1 * a21) + a01 * (b1 * a20 - a10 * b2) + b0 * c02) / det
    return x0, x1, x2, True


def _fmt(angles: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{a:.6g}" for a in angles) + ")"
