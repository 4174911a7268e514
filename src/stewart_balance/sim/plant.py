"""The kinematic plant: motor models + exact FK on a moving base.

The platform has no inertia here: its pose follows the three motor angles through
the exact forward kinematics.  What an IMU on the platform feels is derived from the
sampled pose sequence: the body rate from consecutive world rotations and the
specific force from the second difference of the sensor position plus the base's
own linear acceleration.  Plain floats per tick; the base motion arrives pre-sampled.
"""

import math

from stewart_balance.kinematics.fk import pose_from_motor_angles
from stewart_balance.kinematics.geometry import Geometry
from stewart_balance.kinematics.rotation import euler_from_rotation, rotation_from_euler

GRAVITY_M_S2 = 9.80665
# Warm-started FK stops below this Newton step; quadratic convergence leaves ~1e-16 rad.
PLANT_FK_TOL_RAD = 1e-8

Matrix = tuple[tuple[float, ...], ...]


def _matmul(a: Matrix, b: Matrix) -> Matrix:
    return tuple(
        tuple(a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c] for c in range(3))
        for r in range(3)
    )


class KinematicPlant:
    """Three motors driving the mechanism by FK; the base tilts by roll/pitch (no yaw).

    ``motors``: three motor models (stewart_balance.actuators) with ``step(command,
    dt_s)`` and ``angle_rad``/``speed_rad_s``; ``substeps``: motor integration steps per
    control period.  After :meth:`advance` the attributes hold the state at the end of
    the period: ``motor_angles``, ``mech_pose`` (platform in B), ``platform_roll`` /
    ``platform_pitch`` (world, ZYX), ``body_rate`` (platform frame, rad/s) and
    ``specific_force`` (platform frame, m/s²).
    """

    __slots__ = (
        "geometry",
        "motors",
        "substeps",
        "motor_angles",
        "knees",
        "mech_pose",
        "platform_roll",
        "platform_pitch",
        "body_rate",
        "specific_force",
        "_R_prev",
        "_p_prev",
        "_p_prev2",
        "_steps",
    )

    def __init__(self, geometry: Geometry, motors: tuple[object, ...], substeps: int = 4) -> None:
        self.geometry = geometry
        self.motors = motors
        self.substeps = substeps
        self.reset(0.0, 0.0)

    def reset(self, base_roll: float, base_pitch: float) -> None:
        """Motors at home, the base at the given tilt and at rest."""
        home = self.geometry.home_motor_angle_rad
        for m in self.motors:
            m.reset(home)  # type: ignore[attr-defined]
        self.motor_angles = (home, home, home)
        self.knees: tuple[float, ...] | None = None
        pose, self.knees, _ = pose_from_motor_angles(self.geometry, self.motor_angles)
        self.mech_pose = pose
        R, p = self._world(base_roll, base_pitch)
        self._R_prev = R
        self._p_prev = p
        self._p_prev2 = p
        self._steps = 0
        self.platform_roll, self.platform_pitch, _ = euler_from_rotation(R)
        self.body_rate = (0.0, 0.0, 0.0)
        self.specific_force = self._specific_force(R, (0.0, 0.0, 0.0))

    def _world(
        self, base_roll: float, base_pitch: float
    ) -> tuple[Matrix, tuple[float, float, float]]:
        """World rotation of the platform and the world position of its origin."""
        x, y, z, r, p, yw = self.mech_pose
        Rb = rotation_from_euler(base_roll, base_pitch, 0.0)
        R = _matmul(Rb, rotation_from_euler(r, p, yw))
        pos = (
            Rb[0][0] * x + Rb[0][1] * y + Rb[0][2] * z,
            Rb[1][0] * x + Rb[1][1] * y + Rb[1][2] * z,
            Rb[2][0] * x + Rb[2][1] * y + Rb[2][2] * z,
        )
        return R, pos

    @staticmethod
    def _specific_force(R: Matrix, acc_w: tuple[float, float, float]) -> tuple[float, float, float]:
        """f_S = Rᵀ·(a_W + g·z_W): what an accelerometer on the platform reads."""
        ax, ay, az = acc_w[0], acc_w[1], acc_w[2] + GRAVITY_M_S2
        return (
            R[0][0] * ax + R[1][0] * ay + R[2][0] * az,
            R[0][1] * ax + R[1][1] * ay + R[2][1] * az,
            R[0][2] * ax + R[1][2] * ay + R[2][2] * az,
        )

    def advance(
        self,
        commands: tuple[float, ...],
        dt_s: float,
        base_roll: float,
        base_pitch: float,
        base_acc_w: tuple[float, float, float],
    ) -> None:
        """Run the motors for one control period and update the platform's true motion.

        base_roll/base_pitch: the base tilt at the end of the period (rad);
        base_acc_w: the base's linear acceleration in the world then (m/s²).
        """
        h = dt_s / self.substeps
        m0, m1, m2 = self.motors
        c0, c1, c2 = commands
        for _ in range(self.substeps):
            m0.step(c0, h)  # type: ignore[attr-defined]
            m1.step(c1, h)  # type: ignore[attr-defined]
            m2.step(c2, h)  # type: ignore[attr-defined]
        angles = (m0.angle_rad, m1.angle_rad, m2.angle_rad)  # type: ignore[attr-defined]
        self.motor_angles = angles
        pose, self.knees, _ = pose_from_motor_angles(
            self.geometry, angles, self.knees, PLANT_FK_TOL_RAD, check_limits=False
        )
        self.mech_pose = pose
        R, p = self._world(base_roll, base_pitch)
        Rp = self._R_prev
        # Body rate from the relative rotation Rpᵀ·R ≈ I + [ω·dt]× (skew part).
        # Only its six off-diagonal entries rel_rc = Σ_i Rp[i][r]·R[i][c] are needed.
        r01 = Rp[0][0] * R[0][1] + Rp[1][0] * R[1][1] + Rp[2][0] * R[2][1]
        r02 = Rp[0][0] * R[0][2] + Rp[1][0] * R[1][2] + Rp[2][0] * R[2][2]
        r10 = Rp[0][1] * R[0][0] + Rp[1][1] * R[1][0] + Rp[2][1] * R[2][0]
        r12 = Rp[0][1] * R[0][2] + Rp[1][1] * R[1][2] + Rp[2][1] * R[2][2]
        r20 = Rp[0][2] * R[0][0] + Rp[1][2] * R[1][0] + Rp[2][2] * R[2][0]
        r21 = Rp[0][2] * R[0][1] + Rp[1][2] * R[1][1] + Rp[2][2] * R[2][1]
        k = 0.5 / dt_s
        self.body_rate = ((r21 - r12) * k, (r02 - r20) * k, (r10 - r01) * k)
        self._steps += 1
        if self._steps >= 2:
            inv = 1.0 / (dt_s * dt_s)
            pp, pp2 = self._p_prev, self._p_prev2
            acc = (
                base_acc_w[0] + (p[0] - 2.0 * pp[0] + pp2[0]) * inv,
                base_acc_w[1] + (p[1] - 2.0 * pp[1] + pp2[1]) * inv,
                base_acc_w[2] + (p[2] - 2.0 * pp[2] + pp2[2]) * inv,
            )
        else:
            acc = base_acc_w
        self.specific_force = self._specific_force(R, acc)
        self._p_prev2 = self._p_prev
        self._p_prev = p
        self._R_prev = R
        roll = math.atan2(R[2][1], R[2][2])
        s = -R[2][0]
        s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
        self.platform_roll = roll
        self.platform_pitch = math.asin(s)
