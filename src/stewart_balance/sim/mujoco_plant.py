"""The MuJoCo plant: the 3-RRS mechanism's rigid-body dynamics, with the motor models.

Same interface as :class:`~stewart_balance.sim.plant.KinematicPlant`, so the simulator
runs either.  Per control period of length dt the plant

1. drives the base: its roll and pitch follow the parabola through the last three samples
   (position and central-difference velocity written at the period's start, the constant
   second difference applied as acceleration through the huge base armature, see
   :mod:`~stewart_balance.sim.mjcf`), and its linear acceleration a_B enters as gravity
   g − a_B (exact for a translating frame);
2. runs n = dt / physics_step physics steps; before each one every motor model's
   ``torque_nm(command, angle, speed, h)`` gives the actuator torque from the joint's
   current angle and speed (the PWM latch, the back-EMF, the torque–speed line all act
   per step), after each one the joint's angle and speed are written back to the motor;
3. reads the state at the period's end: motor angles, the platform pose in B and in the
   world, the body rate (the free joint's angular velocity, platform frame) and the
   specific force f_P = Rᵀ·(ā − g_eff) from the platform origin's mean acceleration over
   the period, ā = Δv/dt (a boxcar centred 1 ms back; the kinematic plant's second
   difference is centred 2 ms back).

The payload (``Payload``) is a welded body whose mass is switched on at its placement time.
"""

import math

import mujoco  # type: ignore[import-untyped]

from stewart_balance.config.plant import PlantConfig
from stewart_balance.errors import PhysicsDivergedError
from stewart_balance.kinematics.geometry import Geometry
from stewart_balance.sim.mjcf import BASE_ARMATURE_KGM2, mjcf_xml, motor_joint_of
from stewart_balance.sim.plant import GRAVITY_M_S2

Matrix = tuple[tuple[float, ...], ...]


class Payload:
    """A rigid mass on the platform: ``mass_kg``, centre of mass ``offset_m`` in P (m, 3),
    principal inertia ``inertia_kgm2`` (kg·m², 3, axes of P), placed at ``time_s`` (s,
    0 = there from the start)."""

    __slots__ = ("inertia_kgm2", "mass_kg", "offset_m", "time_s")

    def __init__(
        self,
        mass_kg: float = 0.0,
        offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
        inertia_kgm2: tuple[float, float, float] = (0.0, 0.0, 0.0),
        time_s: float = 0.0,
    ) -> None:
        self.mass_kg = mass_kg
        self.offset_m = offset_m
        self.inertia_kgm2 = inertia_kgm2
        self.time_s = time_s


def _rot_from_quat(w: float, x: float, y: float, z: float) -> Matrix:
    """Rotation matrix of a unit quaternion (w, x, y, z) (MuJoCo's order)."""
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def _base_rotation(roll: float, pitch: float) -> Matrix:
    """Ry(pitch)·Rx(roll): the base's world rotation (ZYX, no yaw)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    return ((cp, sp * sr, sp * cr), (0.0, cr, -sr), (-sp, cp * sr, cp * cr))


def _quat_from_base(roll: float, pitch: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of Ry(pitch)·Rx(roll)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    return (cp * cr, cp * sr, sp * cr, -sp * sr)


class MujocoPlant:
    """Three motors driving the mechanism simulated by MuJoCo on a moving base.

    ``geometry``: the mechanism; ``motors``: three motor models (stewart_balance.actuators)
    with ``torque_nm`` and the joint parameters ``inertia_kgm2``,
    ``output_viscous_nms_rad``, ``output_coulomb_nm``, ``angle_min_rad``/``angle_max_rad``;
    ``plant``: the ``[plant]`` section (physics step, masses, constraint stiffness);
    ``payload``: the mass on the platform.  After :meth:`advance` the attributes hold the
    state at the end of the period as in ``KinematicPlant``: ``motor_angles`` (rad),
    ``mech_pose`` (platform in B: x, y, z m; roll, pitch, yaw rad), ``platform_roll`` /
    ``platform_pitch`` (world, ZYX, rad), ``body_rate`` (platform frame, rad/s),
    ``specific_force`` (platform frame, m/s²); and ``motor_torque_nm`` (each motor's mean
    torque over the period, N·m), ``joint_gap_m`` (largest spherical-joint gap at the last
    physics step, m; only with ``monitor_gap``) and ``max_joint_gap_m`` (since reset).
    """

    __slots__ = (
        "body_rate",
        "geometry",
        "joint_gap_m",
        "max_joint_gap_m",
        "mech_pose",
        "model",
        "data",
        "monitor_gap",
        "motor_angles",
        "motor_torque_nm",
        "motors",
        "payload",
        "payload_placed",
        "physics_step_s",
        "platform_pitch",
        "platform_roll",
        "specific_force",
        "time_s",
        "torque_log",
        "_base_prev",
        "_base_now",
        "_crank_slice",
        "_ctrl",
        "_gravity",
        "_is_dc",
        "_payload_body",
        "_qfrc",
        "_qpos",
        "_qvel",
        "_scratch",
        "_dt_cache",
    )

    def __init__(
        self,
        geometry: Geometry,
        motors: tuple[object, ...],
        plant: PlantConfig,
        payload: Payload | None = None,
        sensors: bool = False,
    ) -> None:
        self.geometry = geometry
        self.motors = motors
        self.payload = payload if payload is not None else Payload()
        self.physics_step_s = plant.physics_step_s
        p = self.payload
        joints = (motor_joint_of(motors[0]), motor_joint_of(motors[1]), motor_joint_of(motors[2]))
        xml = mjcf_xml(
            geometry,
            plant,
            joints,
            p.mass_kg,
            p.offset_m,
            p.inertia_kgm2,
            plant.physics_step_s,
            sensors,
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        m, d = self.model, self.data
        adr = [int(m.jnt_qposadr[m.joint(f"crank_{i}").id]) for i in range(3)]
        dadr = [int(m.jnt_dofadr[m.joint(f"crank_{i}").id]) for i in range(3)]
        # The generated tree puts the three cranks at equal strides in qpos and qvel.
        stride = adr[1] - adr[0]
        if adr[2] - adr[1] != stride or dadr != adr:
            raise RuntimeError("unexpected joint layout in the generated MJCF")
        self._crank_slice = slice(adr[0], adr[2] + 1, stride)
        if [int(m.jnt_qposadr[m.joint(n).id]) for n in ("base_pitch", "base_roll")] != [0, 1]:
            raise RuntimeError("unexpected base joint layout in the generated MJCF")
        if int(m.jnt_qposadr[m.joint("platform").id]) != 8 or m.nv != 14:
            raise RuntimeError("unexpected platform joint layout in the generated MJCF")
        self._payload_body = int(m.body("payload").id)
        self._qpos = d.qpos
        self._qvel = d.qvel
        self._ctrl = d.ctrl
        self._qfrc = d.qfrc_applied
        self._gravity = m.opt.gravity
        self._dt_cache = (-1.0, 1, 0.0)
        self._is_dc = bool(getattr(motors[0], "command_is_voltage", False))
        self.monitor_gap = False
        self.torque_log: list[tuple[float, float, float]] | None = None
        self.reset(0.0, 0.0)

    def _set_payload_mass(self, on: bool) -> None:
        m = self.model
        b = self._payload_body
        p = self.payload
        m.body_mass[b] = p.mass_kg if on else 0.0
        m.body_inertia[b] = p.inertia_kgm2 if on else (0.0, 0.0, 0.0)
        # Constants derived from the masses (subtree masses, the solver's inverse weights).
        mujoco.mj_setConst(m, self._scratch)
        self.payload_placed = on

    def reset(self, base_roll: float, base_pitch: float) -> None:
        """Motors at home, the mechanism assembled at home on the base tilted by
        ``base_roll``/``base_pitch`` (rad), everything at rest."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        home = self.geometry.home_motor_angle_rad
        for mot in self.motors:
            mot.reset(home)  # type: ignore[attr-defined]
        self._set_payload_mass(self.payload.mass_kg > 0.0 and self.payload.time_s <= 0.0)
        q = self._qpos
        q[0] = base_pitch
        q[1] = base_roll
        Rb = _base_rotation(base_roll, base_pitch)
        h = self.geometry.home_height_m
        q[8] = Rb[0][2] * h
        q[9] = Rb[1][2] * h
        q[10] = Rb[2][2] * h
        q[11:15] = _quat_from_base(base_roll, base_pitch)
        self._gravity[:] = (0.0, 0.0, -GRAVITY_M_S2)
        self._qfrc[:] = 0.0
        mujoco.mj_forward(m, d)
        self._base_prev = (base_roll, base_pitch)
        self._base_now = (base_roll, base_pitch)
        self.time_s = 0.0
        self.joint_gap_m = 0.0
        self.max_joint_gap_m = 0.0
        self.motor_torque_nm = (0.0, 0.0, 0.0)
        self.motor_angles = (home, home, home)
        R = self._read_state()
        self.body_rate = (0.0, 0.0, 0.0)
        self.specific_force = (
            R[2][0] * GRAVITY_M_S2,
            R[2][1] * GRAVITY_M_S2,
            R[2][2] * GRAVITY_M_S2,
        )

    def _read_state(self) -> Matrix:
        """Pose in B and world tilt from qpos (the period's end state); returns R (P → W).

        With the base at the world origin rotated by Rb = Ry(θ_b)·Rx(φ_b), the platform in
        B is R_B = Rbᵀ·R and T_B = Rbᵀ·p; computed on the quaternions, unrolled (per tick).
        """
        x = self._qpos.tolist()
        pb, rb = x[0], x[1]
        px, py, pz = x[8], x[9], x[10]
        w, qx, qy, qz = x[11], x[12], x[13], x[14]
        n = 1.0 / math.sqrt(w * w + qx * qx + qy * qy + qz * qz)
        w *= n
        qx *= n
        qy *= n
        qz *= n
        R = _rot_from_quat(w, qx, qy, qz)
        # conj(q_base) ⊗ q_world, q_base = (cp·cr, cp·sr, sp·cr, −sp·sr) at half angles.
        ch, sh = math.cos(0.5 * rb), math.sin(0.5 * rb)
        cq, sq = math.cos(0.5 * pb), math.sin(0.5 * pb)
        bw, bx, by, bz = cq * ch, -cq * sh, -sq * ch, sq * sh
        bw_ = bw * w - bx * qx - by * qy - bz * qz
        bx_ = bw * qx + bx * w + by * qz - bz * qy
        by_ = bw * qy - bx * qz + by * w + bz * qx
        bz_ = bw * qz + bx * qy - by * qx + bz * w
        s = -2.0 * (bx_ * bz_ - bw_ * by_)
        s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
        cr, sr, cp, sp = math.cos(rb), math.sin(rb), math.cos(pb), math.sin(pb)
        self.mech_pose = (
            cp * px - sp * pz,
            sp * sr * px + cr * py + cp * sr * pz,
            sp * cr * px - sr * py + cp * cr * pz,
            math.atan2(2.0 * (by_ * bz_ + bw_ * bx_), 1.0 - 2.0 * (bx_ * bx_ + by_ * by_)),
            math.asin(s),
            math.atan2(2.0 * (bx_ * by_ + bw_ * bz_), 1.0 - 2.0 * (by_ * by_ + bz_ * bz_)),
        )
        self.platform_roll = math.atan2(R[2][1], R[2][2])
        s = -R[2][0]
        s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
        self.platform_pitch = math.asin(s)
        return R

    def advance(
        self,
        commands: tuple[float, ...],
        dt_s: float,
        base_roll: float,
        base_pitch: float,
        base_acc_w: tuple[float, float, float],
    ) -> None:
        """Run the motors and the physics for one control period of ``dt_s`` (s).

        commands: the three motor commands (servo: angle rad; DC: voltage V);
        base_roll/base_pitch: the base tilt at the end of the period (rad);
        base_acc_w: the base's linear acceleration in the world then (m/s², 3).
        Raises PhysicsDivergedError if MuJoCo reports an unstable state.
        """
        m, d = self.model, self.data
        dt_c, n, h = self._dt_cache
        if dt_s != dt_c:
            n = max(1, round(dt_s / self.physics_step_s))
            h = dt_s / n
            m.opt.timestep = h
            self._dt_cache = (dt_s, n, h)
        sim_time = d.time
        p = self.payload
        if not self.payload_placed and p.mass_kg > 0.0 and self.time_s + 0.5 * dt_s >= p.time_s:
            self._set_payload_mass(True)
        # Base: parabola through the samples k−1, k, k+1 (eq. of a uniformly accelerated
        # angle); position and velocity at t_k, constant acceleration over the period.
        r0, p0 = self._base_prev
        r1, p1 = self._base_now
        inv2 = 0.5 / dt_s
        inv_sq = 1.0 / (dt_s * dt_s)
        q, v = self._qpos, self._qvel
        q[0] = p1
        q[1] = r1
        v[0] = (base_pitch - p0) * inv2
        v[1] = (base_roll - r0) * inv2
        qf = self._qfrc
        qf[0] = BASE_ARMATURE_KGM2 * (base_pitch - 2.0 * p1 + p0) * inv_sq
        qf[1] = BASE_ARMATURE_KGM2 * (base_roll - 2.0 * r1 + r0) * inv_sq
        self._base_prev = self._base_now
        self._base_now = (base_roll, base_pitch)
        grav = self._gravity
        grav[0] = -base_acc_w[0]
        grav[1] = -base_acc_w[1]
        grav[2] = -GRAVITY_M_S2 - base_acc_w[2]

        m0, m1, m2 = self.motors
        c0, c1, c2 = commands
        tq0 = m0.torque_nm  # type: ignore[attr-defined]
        tq1 = m1.torque_nm  # type: ignore[attr-defined]
        tq2 = m2.torque_nm  # type: ignore[attr-defined]
        ctrl = self._ctrl
        sl = self._crank_slice
        a0, a1, a2 = q[sl].tolist()
        w0, w1, w2 = v[sl].tolist()
        v_start = v[8:11].tolist()
        s0 = s1 = s2 = 0.0
        step = mujoco.mj_step
        for _ in range(n):
            t0 = tq0(c0, a0, w0, h)
            t1 = tq1(c1, a1, w1, h)
            t2 = tq2(c2, a2, w2, h)
            ctrl[0] = t0
            ctrl[1] = t1
            ctrl[2] = t2
            s0 += t0
            s1 += t1
            s2 += t2
            step(m, d)
            a0, a1, a2 = q[sl].tolist()
            w0, w1, w2 = v[sl].tolist()
        # MuJoCo resets the data (time back to 0) when the acceleration goes bad.
        if d.time < sim_time + 0.5 * dt_s or not (math.isfinite(a0 + a1 + a2 + w0 + w1 + w2)):
            raise PhysicsDivergedError(
                f"MuJoCo became unstable at t = {self.time_s + dt_s:.4f} s (time step {h:g} s); "
                "try a smaller [plant] physics_step_s or a softer constraint_timeconst_s"
            )
        self.time_s += dt_s
        inv_n = 1.0 / n
        self.motor_torque_nm = (s0 * inv_n, s1 * inv_n, s2 * inv_n)
        if self.torque_log is not None:
            self.torque_log.append(self.motor_torque_nm)
        m0.angle_rad = a0  # type: ignore[attr-defined]
        m1.angle_rad = a1  # type: ignore[attr-defined]
        m2.angle_rad = a2  # type: ignore[attr-defined]
        m0.speed_rad_s = w0  # type: ignore[attr-defined]
        m1.speed_rad_s = w1  # type: ignore[attr-defined]
        m2.speed_rad_s = w2  # type: ignore[attr-defined]
        if self._is_dc:
            # The DC model's encoder: floor(θ/step) whole counts, homed at 0 (dc_motor.py).
            for mot, a in ((m0, a0), (m1, a1), (m2, a2)):
                st = mot.encoder_step_rad  # type: ignore[attr-defined]
                mot.encoder_angle_rad = st * math.floor(a / st)  # type: ignore[attr-defined]
        self.motor_angles = (a0, a1, a2)
        R = self._read_state()
        v_end = v[8:14].tolist()
        self.body_rate = (v_end[3], v_end[4], v_end[5])
        # Mean acceleration of the platform origin over the period (world frame): a boxcar
        # that keeps physics-step chatter (a servo toggling at its dead-band edge) from
        # aliasing into the 500 Hz samples, as the sensor's own low-pass would.
        k = 1.0 / dt_s
        ax = (v_end[0] - v_start[0]) * k - grav[0]
        ay = (v_end[1] - v_start[1]) * k - grav[1]
        az = (v_end[2] - v_start[2]) * k - grav[2]
        self.specific_force = (
            R[0][0] * ax + R[1][0] * ay + R[2][0] * az,
            R[0][1] * ax + R[1][1] * ay + R[2][1] * az,
            R[0][2] * ax + R[1][2] * ay + R[2][2] * az,
        )
        if self.monitor_gap:
            e = self.data.efc_pos[:9].tolist()
            gap = max(
                math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]),
                math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5]),
                math.sqrt(e[6] * e[6] + e[7] * e[7] + e[8] * e[8]),
            )
            self.joint_gap_m = gap
            if gap > self.max_joint_gap_m:
                self.max_joint_gap_m = gap
