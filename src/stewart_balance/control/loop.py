"""The control step: the one place where the stages are wired together.

Both the simulator and the hardware runtime call :meth:`ControlStep.step` once per
tick with one IMU sample:

    IMU sample → estimator → base tilt inferred from the platform IMU and the
    mechanism pose → set-point that levels the platform (eqs. (1)-(2), exact or the
    paper's small-angle form) + outer PI on the remaining tilt + prediction over the
    actuator latency → exact IK → three PIDs (DC motors, eq. (23)) or servo angle
    commands.

When the correction is out of reach the nearest reachable tilt in the same
direction is commanded and ``SATURATED`` is flagged; no NaN and nothing beyond the
motor limits ever leaves the step.  Plain ``math`` (per-tick core).
"""

import math

from stewart_balance.control import flags as _flags
from stewart_balance.control.levelling import base_tilt_from_platform, mechanism_tilt_for_level
from stewart_balance.control.mechanism import MechanismEstimate
from stewart_balance.control.pid import Pid
from stewart_balance.control.servo_latch import ServoLatchModel
from stewart_balance.errors import UnreachablePoseError
from stewart_balance.estimation.flags import ACC_REJECTED
from stewart_balance.kinematics.geometry import Geometry
from stewart_balance.kinematics.ik import motor_angles_and_yaw

LEVELLING_EXACT = 0
LEVELLING_PAPER = 1
_SAT_BISECTIONS = 12
# Samples beyond these can come from no MPU-6050 range (±16 g, ±2000 °/s) with margin:
# they are faults (a garbage read), not measurements.
PLAUSIBLE_ACC_M_S2 = 400.0
PLAUSIBLE_GYRO_RAD_S = 70.0
GRAVITY_M_S2 = 9.80665
# The adaptive feed-forward gain (ControlStep._adapt_feed_forward): its signals are
# high-passed with this time constant (s; the vehicle's tilt band starts at 0.3 Hz) and its
# correction stays within this much of identity (five times the MPU-6050's ±3 % scale
# tolerance).
ADAPT_HIGH_PASS_S = 2.0
ADAPT_GAIN_LIMIT = 0.15
ADAPT_PERIOD_S = 0.015  # s between two updates of the adaptive gain (8 ticks at 500 Hz)
_IDENTITY_3X3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
# Time constant of the base IMU's own gravity magnitude (remove_common_acceleration), s.
BASE_GRAVITY_TAU_S = 10.0
# How fast a real gyro reading can change (outlier screening, docs/faults.md D9): the
# platform's angular acceleration.  The MG996R's stall torque on its output-side inertia
# (0.92 N·m / 2e-3 kg·m², config/motor.py) gives the unloaded crank at most 460 rad/s²,
# about half that in platform tilt; the largest change between two samples in any
# fault-free scenario is 175 rad/s² (the 10° base step).  The DLPF's impulse response is
# non-negative with unit DC gain, so its output never changes faster than its input: the
# bound holds for the readings too.  A real change faster than this costs one held sample
# (the next one is always accepted); a spike is dropped.  Accelerometer outliers need no
# rule of their own: one large enough to matter leaves the |f| gate below or clips.
JUMP_GYRO_RAD_S2 = 500.0
# A gap in the data longer than STALE_GAP_S (a long read retry, skipped samples) leaves the
# attitude stale: the gyro saw none of the motion in it (~3° after the 130 ms of a timed-out
# read on the vehicle scenario).  The estimator then restarts in motion (restart_estimator)
# with its current estimate counting as KEEP_S of data in the new mean: off by the missed
# motion, but not unknown.  While the step coasts through the gap the platform follows the
# extrapolated base, so that estimate is off by the extrapolation's error (~1-3°) and the
# accelerometer (the vehicle's acceleration in it: ~3° RMS) has to outweigh it: over ten
# draws of 100 ms of timeouts (docs/faults.md D5) 0.25, 0.5, 1 and 2 s gave 3.36°, 2.52°,
# 2.32° and 2.26° mean peak (2.63°, 2.44°, 2.40° for 0.5-2 s on fifteen other draws), and
# 2 s left 2 of the 10 (3 of the 15) above the fault-free level 3-5 s later: the stale
# offset decays too slowly.  After a gap beyond imu_timeout_s (home commanded)
# the estimate is forgotten.
STALE_GAP_S = 0.05
# The coast's own base tracker (ControlStep._coast_track): its three poles at 5 ms.  Over
# 100 ms of IMU timeouts on the rig (docs/faults.md D5, change 8; 26 draws: seeds 1-5, 6-8
# and 9-13 x onsets 3.0/3.5 s) 2, 3, 4, 5 and 6 ms gave 2.08°, 2.10°, 2.11°, 2.09° and
# 2.10° mean peak against 2.55° with the step's 14.7 ms tracker (8 and 11 ms: 2.17°,
# 2.32°): a plateau, in which 5 ms sits on the slow side (faster poles pass more noise).
COAST_TRACKER_TAU_S = 0.005
# ... but only on a base that moves.  On a still base the servo loop's ~6 Hz limit cycle is
# all the coast tracker sees, and its faster poles carry more of it into a coasted gap than
# the step's tracker does (a 20 ms NACK burst on level-hold moved the commands 2.5 times as
# far as the fault-free loop's).  The coast blends from the step's rate and acceleration to
# its own ones as the coast tracker's rate, RMS over COAST_MOVING_TAU_S, goes from
# COAST_MOVING_LO_RAD_S to COAST_MOVING_HI_RAD_S.  Measured (from 2 s on, 12 s runs, τ 0.5 s):
# level-hold 3.4-4.6 °/s (seeds 1-3), vehicle 21.5-30.4 °/s at least and 35-45 °/s median
# (seeds 1-5), sine 48-50 °/s; τ 0.25 or 1 s gave the same separation.
COAST_MOVING_TAU_S = 0.5
COAST_MOVING_LO_RAD_S = math.radians(8.0)
COAST_MOVING_HI_RAD_S = math.radians(16.0)
KEEP_S = 1.0
# Knocks (docs/faults.md D2): the accelerometer is held at its last accepted reading while
# |specific force| is more than ACC_GATE_M_S2 from g (0.3 g: the vehicle scenario's 0.5 m/s²
# RMS per axis leaves it on 0.3 % of samples with DC motors, none with servos) and for
# ACC_CLIP_HOLD_S after a reading at full scale (twice the 4.9 ms delay of the default DLPF,
# dlpf_cfg 3 [MPU-6000/6050 register map, register 26]: the shock's tail is still in the
# filter's output).  The gyro is used throughout.
ACC_GATE_M_S2 = 0.3 * GRAVITY_M_S2
ACC_CLIP_HOLD_S = 0.01


def _plausible(ax: float, ay: float, az: float, gx: float, gy: float, gz: float) -> bool:
    """False for NaN, inf or a reading no MPU-6050 range can produce."""
    a = PLAUSIBLE_ACC_M_S2
    g = PLAUSIBLE_GYRO_RAD_S
    return (
        -a <= ax <= a
        and -a <= ay <= a
        and -a <= az <= a
        and -g <= gx <= g
        and -g <= gy <= g
        and -g <= gz <= g
    )


def _tracker_gains(tau_s: float, dt_s: float) -> tuple[float, float, float]:
    """The α-β-γ tracker's gains (α, β/dt, 2γ/dt²) for its three poles at
    r = τ/(τ + dt) (τ = ``tau_s``, dt = ``dt_s``, s): α = 1 − r³, β = 1.5·(1 − r)²·(1 + r),
    γ = (1 − r)³/2, the coefficients of (z − r)³ matched to the tracker's characteristic
    polynomial z³ + (α + β + γ − 3)·z² + (3 − 2α − β + γ)·z − (1 − α)."""
    u = 1.0 / (tau_s + dt_s)  # (1 − r)/dt: no division by dt
    q = dt_s * u  # 1 − r
    r = 1.0 - q
    return 1.0 - r * r * r, 1.5 * q * u * (1.0 + r), q * u * u


def _tracker_correct(
    b_roll: float,
    b_pitch: float,
    x_roll: float,
    v_roll: float,
    a_roll: float,
    x_pitch: float,
    v_pitch: float,
    a_pitch: float,
    h: float,
    gains: tuple[float, float, float],
) -> tuple[float, float, float, float, float, float]:
    """One step of the α-β-γ tracker on both axes: the state (tilt x rad, rate v rad/s,
    acceleration a rad/s²) predicted over h (s) at constant acceleration, x̂⁻ = F·x̂, then
    corrected by the innovation e = b − x̂⁻ with ``gains`` (:func:`_tracker_gains`).
    Returns (x, v, a) of roll, then of pitch."""
    g0, g1, g2 = gains
    hh = 0.5 * h * h
    k = 1.0 - g0
    e = b_roll - x_roll - h * v_roll - hh * a_roll
    f = b_pitch - x_pitch - h * v_pitch - hh * a_pitch
    return (
        b_roll - k * e,
        v_roll + h * a_roll + g1 * e,
        a_roll + g2 * e,
        b_pitch - k * f,
        v_pitch + h * a_pitch + g1 * f,
        a_pitch + g2 * f,
    )


class ControlStep:
    """Per-tick controller state and the wiring of the stages.

    Parameters: ``geometry`` (kinematics.geometry.Geometry); ``estimator`` (any object
    with ``update(ax, ay, az, gx, gy, gz, dt_s) -> (roll, pitch)`` and ``last_flags``);
    ``pids``: three ``Pid`` for DC motors (commands in V from angle errors in rad) or
    None for servos (commands are angles in rad); ``levelling`` LEVELLING_EXACT or
    LEVELLING_PAPER; ``level_kp`` (rad/rad), ``level_ki_per_s`` (1/s) and
    ``level_integral_max_rad`` of the outer loop; ``latency_s`` prediction horizon (s);
    ``base_rate_tau_s`` time constant of the filters on the base rate and acceleration
    (s); ``base_tracker_tau_s`` (s, > 0) replaces those filters by a tracker of the
    inferred base (:meth:`_track_base`) whose three poles sit at that time constant
    (0: the filters), and ``base_level_kp`` (rad/rad) adds a proportional correction
    of the platform's remaining tilt to the inferred base, as the two-IMU step's
    ``ff_level_kp`` does; ``actuator_delay_ticks`` and ``actuator_tau_s``: the model of how
    the mechanism follows its commands (a pure delay of that many ticks, then a first-order lag, s,
    whose tilt moves at most ``actuator_rate_max`` rad/s and not at all for a change within
    ``actuator_dead_band`` rad),
    used when no motor angles are measured (servos); with measured angles (DC motors
    with encoders) the mechanism tilt comes from them through the leg Jacobian;
    ``max_tilt_rad`` largest commanded mechanism tilt; ``heave_m`` operating heave (m).
    ``latch_model``: the latch-aware servo model (control/servo_latch.py ServoLatchModel) or
    None; while it is trusted the step uses its tilt and ``latch_prediction`` = (T s, K s²,
    tracker time constant s, P term rad/rad) instead of ``latency_s``,
    ``prediction_accel_s2``, ``base_tracker_tau_s`` and ``base_level_kp``.
    ``coast_own_tracker``: :meth:`coast` extrapolates from its own faster base tracker
    (:meth:`_coast_track`, servos with the base tracker; docs/faults.md D5 change 8).
    Sample screening (docs/faults.md): ``acc_full_scale_m_s2``, ``gyro_full_scale_rad_s``
    the configured ranges; ``stuck_ticks`` repeats that make a stuck sensor;
    ``imu_timeout_s`` (s) without data before the home pose; ``jump_gyro_rad_s2`` the
    largest believable gyro change per second (rad/s²); ``acc_gate_m_s2`` the band around
    g outside which the accelerometer is held (m/s²), ``acc_clip_hold_s`` how long it is
    held after a clipped reading (s); ``stale_gap_s`` (s) without data after which the
    estimator restarts in motion.
    """

    __slots__ = (
        "geometry",
        "estimator",
        "mechanism",
        "pids",
        "levelling",
        "level_kp",
        "level_ki",
        "level_integral_max",
        "latency_s",
        "prediction_accel_s2",
        "base_rate_tau_s",
        "base_tracker_tau_s",
        "base_level_kp",
        "max_tilt_rad",
        "heave_m",
        # state
        "est_roll",
        "est_pitch",
        "base_roll",
        "base_pitch",
        "base_roll_rate",
        "base_pitch_rate",
        "base_roll_acc",
        "base_pitch_acc",
        "_trk_roll",
        "_trk_pitch",
        "_trk_dt",
        "_trk_gains",
        "int_roll",
        "int_pitch",
        "cmd_roll",
        "cmd_pitch",
        "cmd_yaw",
        "setpoints",
        "commands",
        "flags",
        "_started",
        "base_estimator",
        "base_mount",
        "remove_common_acceleration",
        "base_est_roll",
        "base_est_pitch",
        "base_blend_tau_s",
        "ff_latency_s",
        "ff_accel_s2",
        "oracle_latency_s",
        "oracle_accel_s2",
        "base_acc_tau_s",
        "ff_jerk_s3",
        "oracle_jerk_s3",
        "base_jerk_tau_s",
        "base_roll_jerk",
        "base_pitch_jerk",
        "ff_adapt_tau_s",
        "ff_level_kp",
        "ff_adapt_min_rad",
        "ff_gain",
        "_ff_state",
        "_ff_dt",
        "_ff_rate",
        "_base_g",
        "_blend_roll",
        "_blend_pitch",
        "acc_full_scale",
        "gyro_full_scale",
        "stuck_ticks",
        "imu_timeout_s",
        "stale_gap_s",
        "_gap_s",
        "_same_ticks",
        "_same_s",
        "_last_sample",
        "jump_gyro_rad_s2",
        "_jump_held",
        "acc_gate_m_s2",
        "acc_clip_hold_s",
        "_acc_gate_lo2",
        "_acc_gate_hi2",
        "_acc_lo2",
        "_acc_clip_left_s",
        "_acc",
        "_coast_fade_s",
        "coast_roll_rate",
        "coast_pitch_rate",
        "coast_roll_acc",
        "coast_pitch_acc",
        "_ctrk_roll",
        "_ctrk_pitch",
        "_ctrk_dt",
        "_ctrk_gains",
        "_ctrk_on",
        "_ctrk_s2",
        "coast_own_tracker",
        "latch_model",
        "latch_prediction",
        "_pre_latch",
        "_latch_on",
        "latch_switch_tau_s",
        "_sw_roll",
        "_sw_pitch",
        "_sw_k",
        "_sw_armed",
        "_sw_left",
    )

    def __init__(
        self,
        geometry: Geometry,
        estimator: object,
        pids: tuple[Pid, Pid, Pid] | None = None,
        levelling: int = LEVELLING_EXACT,
        level_kp: float = 0.0,
        level_ki_per_s: float = 2.0,
        level_integral_max_rad: float = 0.087,
        latency_s: float = 0.03,
        prediction_accel_s2: float = 0.0,
        base_rate_tau_s: float = 0.015,
        base_tracker_tau_s: float = 0.0,
        base_level_kp: float = 0.0,
        actuator_tau_s: float = 0.03,
        actuator_delay_ticks: int = 0,
        actuator_rate_max: float = math.inf,
        actuator_dead_band: float = 0.0,
        max_tilt_rad: float = 0.436,
        heave_m: float = 0.0,
        base_estimator: object | None = None,
        base_mount: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        remove_common_acceleration: bool = True,
        base_blend_tau_s: float = 0.0,
        ff_latency_s: float | None = None,
        ff_accel_s2: float | None = None,
        oracle_latency_s: float | None = None,
        oracle_accel_s2: float | None = None,
        base_acc_tau_s: float | None = None,
        ff_jerk_s3: float = 0.0,
        oracle_jerk_s3: float = 0.0,
        base_jerk_tau_s: float = 0.01,
        ff_adapt_tau_s: float = 0.0,
        ff_adapt_min_rad: float = 0.0087,
        ff_level_kp: float = 0.0,
        acc_full_scale_m_s2: float = PLAUSIBLE_ACC_M_S2,
        gyro_full_scale_rad_s: float = PLAUSIBLE_GYRO_RAD_S,
        stuck_ticks: int = 50,
        imu_timeout_s: float = 0.2,
        stale_gap_s: float = STALE_GAP_S,
        jump_gyro_rad_s2: float = JUMP_GYRO_RAD_S2,
        acc_gate_m_s2: float = ACC_GATE_M_S2,
        acc_clip_hold_s: float = ACC_CLIP_HOLD_S,
        latch_model: ServoLatchModel | None = None,
        latch_prediction: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        coast_own_tracker: bool = False,
        latch_switch_tau_s: float = 0.0,
    ) -> None:
        self.geometry = geometry
        self.latch_model = latch_model
        self.latch_prediction = latch_prediction
        self._pre_latch = (latency_s, prediction_accel_s2, base_tracker_tau_s, base_level_kp)
        self._latch_on = False
        self.latch_switch_tau_s = latch_switch_tau_s
        self._sw_roll = 0.0
        self._sw_pitch = 0.0
        self._sw_k = 0.0
        self._sw_armed = False
        self._sw_left = 0
        self.estimator = estimator
        self.pids = pids
        self.levelling = levelling
        self.level_kp = level_kp
        self.level_ki = level_ki_per_s
        self.level_integral_max = level_integral_max_rad
        self.latency_s = latency_s
        self.prediction_accel_s2 = prediction_accel_s2
        self.base_rate_tau_s = base_rate_tau_s
        self.base_tracker_tau_s = base_tracker_tau_s
        self.base_level_kp = base_level_kp
        self._trk_dt = 0.0
        self._trk_gains = (0.0, 0.0, 0.0)
        self._ctrk_dt = 0.0
        self._ctrk_gains = (0.0, 0.0, 0.0)
        # Off by default (docs/faults.md D5 change 8): the coast then extrapolates the
        # step's own tracker, as before.
        self.coast_own_tracker = coast_own_tracker
        self.mechanism = MechanismEstimate(
            geometry,
            heave_m,
            actuator_delay_ticks,
            actuator_tau_s,
            actuator_rate_max,
            actuator_dead_band,
        )
        self.max_tilt_rad = max_tilt_rad
        self.heave_m = heave_m
        self.base_estimator = base_estimator
        self.base_mount = base_mount
        self.remove_common_acceleration = remove_common_acceleration
        self.base_blend_tau_s = base_blend_tau_s
        # The feed-forward paths (base IMU, oracle) predict with their own horizon; by
        # default the single-IMU step's.
        self.ff_latency_s = latency_s if ff_latency_s is None else ff_latency_s
        self.ff_accel_s2 = prediction_accel_s2 if ff_accel_s2 is None else ff_accel_s2
        self.oracle_latency_s = latency_s if oracle_latency_s is None else oracle_latency_s
        self.oracle_accel_s2 = prediction_accel_s2 if oracle_accel_s2 is None else oracle_accel_s2
        self.base_acc_tau_s = base_rate_tau_s if base_acc_tau_s is None else base_acc_tau_s
        self.ff_jerk_s3 = ff_jerk_s3
        self.oracle_jerk_s3 = oracle_jerk_s3
        self.base_jerk_tau_s = base_jerk_tau_s
        self.base_roll_jerk = 0.0
        self.base_pitch_jerk = 0.0
        self.ff_adapt_tau_s = ff_adapt_tau_s
        self.ff_adapt_min_rad = ff_adapt_min_rad
        self.ff_level_kp = ff_level_kp
        # Learned gain of the feed-forward (row-major 2×2, on roll and pitch): a property
        # of the base IMU and the mechanism, so it survives reset().
        self.ff_gain = [1.0, 0.0, 0.0, 1.0]
        # high-pass states of b_roll, b_pitch, roll, pitch; running power of the base
        self._ff_state = [0.0, 0.0, 0.0, 0.0, 0.0]
        self._ff_dt = 0.0
        self._ff_rate: tuple[float, float] | None = None
        self._base_g = 0.0
        self.acc_full_scale = acc_full_scale_m_s2
        self.gyro_full_scale = gyro_full_scale_rad_s
        self.stuck_ticks = stuck_ticks
        self.imu_timeout_s = imu_timeout_s
        self.stale_gap_s = stale_gap_s
        self.jump_gyro_rad_s2 = jump_gyro_rad_s2
        self.acc_gate_m_s2 = acc_gate_m_s2
        self.acc_clip_hold_s = acc_clip_hold_s
        lo = max(0.0, GRAVITY_M_S2 - acc_gate_m_s2)
        hi = GRAVITY_M_S2 + acc_gate_m_s2
        self._acc_gate_lo2 = lo * lo
        self._acc_gate_hi2 = hi * hi
        self.reset()

    def reset(self, in_motion: bool = False) -> None:
        """Back to home: level commands, zero integrals, PIDs restarted bumplessly.

        ``in_motion``: the platform may be moving (a restart after the safe pose, not the
        start after the rest calibration): the estimator keeps its learned bias and
        starts from a mean of the coming samples (:meth:`restart_estimator`)."""
        home = self.geometry.home_motor_angle_rad
        if in_motion:
            self.restart_estimator()
        else:
            reset = getattr(self.estimator, "reset", None)
            if reset is not None:
                reset()
        self.est_roll = 0.0
        self.est_pitch = 0.0
        self.base_roll = 0.0
        self.base_pitch = 0.0
        self.base_roll_rate = 0.0
        self.base_pitch_rate = 0.0
        self.base_roll_acc = 0.0
        self.base_pitch_acc = 0.0
        self._trk_roll = 0.0
        self._trk_pitch = 0.0
        self.int_roll = 0.0
        self.int_pitch = 0.0
        self.cmd_roll = 0.0
        self.cmd_pitch = 0.0
        self.cmd_yaw = 0.0
        self.mechanism.reset()
        lm = self.latch_model
        if lm is not None:
            lm.reset(not in_motion)
            self._use_latch_model(False)
        self._sw_roll = 0.0
        self._sw_pitch = 0.0
        self._sw_armed = False
        self._sw_left = 0
        self.setpoints = (home, home, home)
        if self.pids is not None:
            for pid in self.pids:
                pid.reset(home, 0.0)
            self.commands = (0.0, 0.0, 0.0)
        else:
            self.commands = (home, home, home)
        self.flags = 0
        self._started = False
        self.base_est_roll = 0.0
        self.base_est_pitch = 0.0
        self._blend_roll = 0.0
        self._blend_pitch = 0.0
        self._gap_s = 0.0
        self._same_ticks = 0
        self._same_s = 0.0
        self._last_sample = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._jump_held = True  # nothing to compare the first sample with
        self._acc_clip_left_s = 0.0
        self._acc_lo2 = self._acc_gate_lo2  # the gate open (see step())
        self._acc = (0.0, 0.0, GRAVITY_M_S2)
        self._coast_fade_s = 0.0  # > 0: the current gap is being coasted (coast())
        self.coast_roll_rate = 0.0
        self.coast_pitch_rate = 0.0
        self.coast_roll_acc = 0.0
        self.coast_pitch_acc = 0.0
        self._ctrk_roll = 0.0
        self._ctrk_pitch = 0.0
        self._ctrk_on = False  # True once _coast_track has run: coast() uses its estimate
        self._ctrk_s2 = 0.0  # its rate's mean square over COAST_MOVING_TAU_S (rad²/s²)
        base_reset = getattr(self.base_estimator, "reset", None)
        if base_reset is not None:
            base_reset()

    def restart_estimator(self, keep_s: float = 0.0) -> None:
        """Start the estimator afresh in motion: stale attitude forgotten, learned bias kept.

        An estimator with ``restart()`` (the gravity filter, also inside the calibration
        wrapper, whose own state is only its last output) starts from the mean of the
        samples that follow, in which its current estimate counts as ``keep_s`` seconds
        of data (0: forgotten); any other is ``reset()``.
        """
        est = self.estimator
        restart = getattr(getattr(est, "inner", est), "restart", None)
        if restart is not None:
            restart(keep_s)
            return
        reset = getattr(est, "reset", None)
        if reset is not None:
            reset()

    def step(
        self,
        ax: float,
        ay: float,
        az: float,
        gx: float,
        gy: float,
        gz: float,
        motor_angles_rad: tuple[float, ...] | None,
        dt_s: float,
    ) -> tuple[float, float, float]:
        """One tick.  IMU sample in SI (sensor frame); measured motor angles (rad) for DC
        motors (None for servos); dt_s > 0.  Returns the three motor commands (rad for
        servos, V for DC motors); the set-point angles stay in ``setpoints``."""
        if not (0.0 < dt_s < 1.0):  # no usable time step: change nothing
            bad = 0 if _plausible(ax, ay, az, gx, gy, gz) else _flags.IMU_INVALID
            self.flags = _flags.HELD | bad
            return self.commands
        dt_est = self._screen(ax, ay, az, gx, gy, gz, dt_s, True)
        if dt_est < 0.0:
            return self._hold(motor_angles_rad, dt_s)
        n2 = ax * ax + ay * ay + az * az
        if self._acc_lo2 < n2 < self._acc_gate_hi2:
            self._acc = (ax, ay, az)
            acc_held = 0
        else:
            ax, ay, az = self._knock(dt_s)
            acc_held = ACC_REJECTED
        roll, pitch = self.estimator.update(ax, ay, az, gx, gy, gz, dt_est)  # type: ignore[attr-defined]
        est_flags = getattr(self.estimator, "last_flags", 0) & _flags.ESTIMATOR_MASK
        flags = est_flags | acc_held
        if est_flags & 7:  # the estimator skipped this sample itself
            flags |= _flags.IMU_INVALID
        self.est_roll = roll
        self.est_pitch = pitch
        mech = self.mechanism
        lm = self.latch_model
        if motor_angles_rad is not None:
            self._mechanism_from_encoders(motor_angles_rad)
        elif lm is None:  # servos: the model follows the commanded tilt
            mech.follow(self.cmd_roll, self.cmd_pitch, self.cmd_yaw, dt_s)
        else:  # servos, the latch-aware model (its frame estimate reads the gyro)
            self._follow_latch(lm, gx, gy, True, dt_s)

        # The base, inferred from the platform IMU and the mechanism pose.
        if self.levelling == LEVELLING_EXACT:
            b_roll, b_pitch = base_tilt_from_platform(roll, pitch, mech.roll, mech.pitch, mech.yaw)
        else:  # eqs. (1)-(2): small-angle difference
            b_roll = roll - mech.roll
            b_pitch = pitch - mech.pitch
        self._update_base(b_roll, b_pitch, dt_est)
        kp = self.base_level_kp
        if kp != 0.0:
            # Proportional feedback on the remaining tilt as a correction of the base
            # (+kp·tilt here is −kp·tilt in the set-point), as in step_two_imus.
            b_roll += kp * roll
            b_pitch += kp * pitch
        return self._act(
            b_roll,
            b_pitch,
            self.base_roll_rate,
            self.base_pitch_rate,
            self.base_roll_acc,
            self.base_pitch_acc,
            roll,
            pitch,
            motor_angles_rad,
            dt_s,
            flags,
        )

    def _knock(self, dt_s: float) -> tuple[float, float, float]:
        """A sample whose |f| is far from g (a knock: its edges below full scale are no
        tilt): the accelerometer reading to use instead, the last accepted one (m/s²); the
        gyro goes on (D2).  After a reading at full scale the gate stays closed
        (``_acc_lo2`` = inf) for ``acc_clip_hold_s``; this counts that time down by dt_s (s)."""
        left = self._acc_clip_left_s
        if left > 0.0:
            left -= dt_s
            self._acc_clip_left_s = left
            if left < 0.5 * dt_s:
                self._acc_lo2 = self._acc_gate_lo2
        return self._acc

    def _update_base(self, b_roll: float, b_pitch: float, dt_s: float) -> None:
        """Take the base inferred from one sample (rad; dt_s since the last inferred base,
        s, skipped samples included): its rate and acceleration from the tracker (servos,
        :meth:`_track_base`) or from filtered differences, then the base itself.  The one
        place both :meth:`step` and :meth:`catch_up` infer the base's motion."""
        if self.base_tracker_tau_s > 0.0:
            # The servo path: rate and acceleration of the base from a tracker; the
            # inferred base itself enters the prediction unfiltered, as below.
            self._track_base(b_roll, b_pitch, dt_s)
            if self.coast_own_tracker:
                self._coast_track(b_roll, b_pitch, dt_s)
        elif self._started:
            # Filtered first and second differences of the inferred base tilt; the tilt
            # itself enters the prediction unfiltered (no added lag).  They are taken
            # over the time since the last inferred base (dt_s: skipped samples
            # included), not over one tick: after a gap the base moved for the whole gap.
            a = dt_s / (self.base_rate_tau_s + dt_s)
            rr = self.base_roll_rate + a * ((b_roll - self.base_roll) / dt_s - self.base_roll_rate)
            pr = self.base_pitch_rate + a * (
                (b_pitch - self.base_pitch) / dt_s - self.base_pitch_rate
            )
            self.base_roll_acc += a * ((rr - self.base_roll_rate) / dt_s - self.base_roll_acc)
            self.base_pitch_acc += a * ((pr - self.base_pitch_rate) / dt_s - self.base_pitch_acc)
            self.base_roll_rate = rr
            self.base_pitch_rate = pr
        self.base_roll = b_roll
        self.base_pitch = b_pitch
        self._started = True

    def _track_base(self, b_roll: float, b_pitch: float, dt_s: float) -> None:
        """Advance the tracker of the inferred base (rad) by dt_s (s): tilt, rate, acceleration.

        A constant-acceleration model (x = tilt, rate, acceleration; the steady-state
        Kalman filter of a white-jerk base, the α-β-γ filter) corrected by the innovation
        e = b − x̂⁻ with gains that put its three poles at r = τ/(τ + dt)
        (:func:`_tracker_gains`, :func:`_tracker_correct`).  Unlike two
        cascaded first-order filters of differences it has no lag for a base of constant
        acceleration, so the prediction can look far ahead without the filters' lag in its
        way.  dt_s includes skipped samples (the base moved for the whole gap); the gains
        follow it.  The first call after :meth:`reset` starts the tracker at b with zero
        rate; after a restart of the estimator (a gap longer than ``stale_gap_s``) it starts
        at b with the rate and acceleration it has, as the filtered differences do: the
        pre-gap ones after a held gap, the coast's extrapolation after a coasted one
        (:meth:`_end_coast`).
        """
        if not self._started:
            self._trk_roll = b_roll
            self._trk_pitch = b_pitch
            return
        if dt_s != self._trk_dt:
            self._trk_gains = _tracker_gains(self.base_tracker_tau_s, dt_s)
            self._trk_dt = dt_s
        (
            self._trk_roll,
            self.base_roll_rate,
            self.base_roll_acc,
            self._trk_pitch,
            self.base_pitch_rate,
            self.base_pitch_acc,
        ) = _tracker_correct(
            b_roll,
            b_pitch,
            self._trk_roll,
            self.base_roll_rate,
            self.base_roll_acc,
            self._trk_pitch,
            self.base_pitch_rate,
            self.base_pitch_acc,
            dt_s,
            self._trk_gains,
        )

    def _coast_track(self, b_roll: float, b_pitch: float, dt_s: float) -> None:
        """Advance the coast's own tracker of the inferred base (rad) by dt_s (s): the
        α-β-γ filter of :meth:`_track_base` with its poles at ``COAST_TRACKER_TAU_S``
        (5 ms) instead of ``base_tracker_tau_s``.  Its rate and acceleration
        (``coast_roll_rate`` ..., rad/s, rad/s²) are used only by :meth:`coast` and
        :meth:`_end_coast`, never by :meth:`step`'s commands: the 100 ms extrapolation of a
        coasted gap is limited by the lag of the acceleration (~50 ms from the 14.7 ms
        tracker on the vehicle scenario), not by its noise or the servo loop's limit cycle
        in it (docs/faults.md D5, change 8).  Starts and restarts as :meth:`_track_base`.
        Runs only with ``coast_own_tracker`` on."""
        self._ctrk_on = True
        if not self._started:
            self._ctrk_roll = b_roll
            self._ctrk_pitch = b_pitch
            return
        if dt_s != self._ctrk_dt:
            self._ctrk_gains = _tracker_gains(COAST_TRACKER_TAU_S, dt_s)
            self._ctrk_dt = dt_s
        (
            self._ctrk_roll,
            self.coast_roll_rate,
            self.coast_roll_acc,
            self._ctrk_pitch,
            self.coast_pitch_rate,
            self.coast_pitch_acc,
        ) = _tracker_correct(
            b_roll,
            b_pitch,
            self._ctrk_roll,
            self.coast_roll_rate,
            self.coast_roll_acc,
            self._ctrk_pitch,
            self.coast_pitch_rate,
            self.coast_pitch_acc,
            dt_s,
            self._ctrk_gains,
        )
        r2 = (
            self.coast_roll_rate * self.coast_roll_rate
            + self.coast_pitch_rate * self.coast_pitch_rate
        )
        self._ctrk_s2 += dt_s / (COAST_MOVING_TAU_S + dt_s) * (r2 - self._ctrk_s2)

    def _coast_motion(self) -> tuple[float, float, float, float]:
        """The base (roll rate, pitch rate rad/s, roll acceleration, pitch acceleration
        rad/s²) a coasted gap extrapolates from: once the coast tracker runs
        (:meth:`_coast_track`: ``coast_own_tracker`` on, servos with the base tracker), its
        own on a moving base and the step's on a still one, blended in between by the
        coast tracker's RMS rate (COAST_MOVING_LO_RAD_S .. COAST_MOVING_HI_RAD_S); else the
        step's own (DC motors' filtered differences, the two-IMU step)."""
        rr = self.base_roll_rate
        pr = self.base_pitch_rate
        ar = self.base_roll_acc
        ap = self.base_pitch_acc
        if not (self._ctrk_on and self.coast_own_tracker):
            return rr, pr, ar, ap
        w = (math.sqrt(self._ctrk_s2) - COAST_MOVING_LO_RAD_S) / (
            COAST_MOVING_HI_RAD_S - COAST_MOVING_LO_RAD_S
        )
        if w <= 0.0:
            return rr, pr, ar, ap
        if w >= 1.0:
            return (
                self.coast_roll_rate,
                self.coast_pitch_rate,
                self.coast_roll_acc,
                self.coast_pitch_acc,
            )
        return (
            rr + w * (self.coast_roll_rate - rr),
            pr + w * (self.coast_pitch_rate - pr),
            ar + w * (self.coast_roll_acc - ar),
            ap + w * (self.coast_pitch_acc - ap),
        )

    def step_with_base(
        self,
        base_roll: float,
        base_pitch: float,
        base_roll_rate: float,
        base_pitch_rate: float,
        platform_roll: float,
        platform_pitch: float,
        motor_angles_rad: tuple[float, ...] | None,
        dt_s: float,
        base_roll_acc: float = 0.0,
        base_pitch_acc: float = 0.0,
    ) -> tuple[float, float, float]:
        """One tick from known base motion instead of the platform IMU (rad, rad/s, rad/s²).

        The simulator's oracle mode (perfect knowledge of the base, the yardstick for
        what any estimator can reach) and a base-mounted IMU call this; the set-point,
        prediction, outer loop, IK and PIDs are the same as in :meth:`step`.
        """
        if not (0.0 < dt_s < 1.0):
            self.flags = _flags.HELD
            return self.commands
        self.est_roll = platform_roll
        self.est_pitch = platform_pitch
        self._advance_mechanism_model(dt_s)
        J = self.oracle_jerk_s3
        if self._started:
            self.base_roll_jerk = (base_roll_acc - self.base_roll_acc) / dt_s
            self.base_pitch_jerk = (base_pitch_acc - self.base_pitch_acc) / dt_s
        else:
            self.base_roll_jerk = self.base_pitch_jerk = 0.0
        self.base_roll_rate = base_roll_rate
        self.base_pitch_rate = base_pitch_rate
        self.base_roll_acc = base_roll_acc
        self.base_pitch_acc = base_pitch_acc
        self.base_roll = base_roll
        self.base_pitch = base_pitch
        self._started = True
        T = self.oracle_latency_s
        K = self.oracle_accel_s2
        return self._act(
            base_roll + base_roll_rate * T + base_roll_acc * K + self.base_roll_jerk * J,
            base_pitch + base_pitch_rate * T + base_pitch_acc * K + self.base_pitch_jerk * J,
            0.0,
            0.0,
            0.0,
            0.0,
            platform_roll,
            platform_pitch,
            motor_angles_rad,
            dt_s,
            0,
        )

    def step_two_imus(
        self,
        ax: float,
        ay: float,
        az: float,
        gx: float,
        gy: float,
        gz: float,
        bax: float,
        bay: float,
        baz: float,
        bgx: float,
        bgy: float,
        bgz: float,
        motor_angles_rad: tuple[float, ...] | None,
        dt_s: float,
    ) -> tuple[float, float, float]:
        """One tick with a second IMU on the base (its axes in the sensor frame, SI).

        The base IMU measures the base's tilt and rate directly, so the set-point no longer
        rests on a model of the motors: feed-forward of the base predicted over the latency,
        feedback (outer PI) on the platform.  The base's linear acceleration, which an
        accelerometer cannot tell from tilt, is measured by the base IMU and removed from
        the platform accelerometer first: f_P − R_PBᵀ·(f_B − g·u_B), u_B = world up in the
        base frame.  If the base sample is unusable, this tick falls back to :meth:`step`
        (single IMU) and raises BASE_IMU_FALLBACK.
        """
        be = self.base_estimator
        a = PLAUSIBLE_ACC_M_S2
        w = PLAUSIBLE_GYRO_RAD_S
        if (
            be is None
            or not (0.0 < dt_s < 1.0)
            or not (-a <= bax <= a and -a <= bay <= a and -a <= baz <= a)  # _plausible, inline
            or not (-w <= bgx <= w and -w <= bgy <= w and -w <= bgz <= w)
        ):
            self._ff_rate = None
            cmd = self.step(ax, ay, az, gx, gy, gz, motor_angles_rad, dt_s)
            self.flags |= _flags.BASE_IMU_FALLBACK
            return cmd
        m = self.base_mount  # sensor axes → base frame
        if m == _IDENTITY_3X3:  # the usual mounting: spare 18 products per tick
            fbx, fby, fbz, wbx, wby, wbz = bax, bay, baz, bgx, bgy, bgz
        else:
            fbx = m[0] * bax + m[1] * bay + m[2] * baz
            fby = m[3] * bax + m[4] * bay + m[5] * baz
            fbz = m[6] * bax + m[7] * bay + m[8] * baz
            wbx = m[0] * bgx + m[1] * bgy + m[2] * bgz
            wby = m[3] * bgx + m[4] * bgy + m[5] * bgz
            wbz = m[6] * bgx + m[7] * bgy + m[8] * bgz
        b_roll, b_pitch = be.update(fbx, fby, fbz, wbx, wby, wbz, dt_s)  # type: ignore[attr-defined]
        if getattr(be, "last_flags", 0) & 7:  # NaN, saturation or bad dt on the base IMU
            self._ff_rate = None
            cmd = self.step(ax, ay, az, gx, gy, gz, motor_angles_rad, dt_s)
            self.flags |= _flags.BASE_IMU_FALLBACK
            return cmd
        self.base_est_roll = b_roll
        self.base_est_pitch = b_pitch
        if motor_angles_rad is None:
            self.mechanism.follow(self.cmd_roll, self.cmd_pitch, self.cmd_yaw, dt_s)
        else:
            self._mechanism_from_encoders(motor_angles_rad)
        # Base gyro rates first (before the tilt blend below shifts b_roll, b_pitch).
        if self.remove_common_acceleration:
            # Gravity as the base IMU itself sees it: its tilt before the level offsets
            # (which hold its zero-g offsets and mounting) were taken off.
            raw_roll = b_roll + getattr(be, "init_roll_rad", 0.0)
            raw_pitch = b_pitch + getattr(be, "init_pitch_rad", 0.0)
            # Gravity's magnitude as the base IMU reads it (its z scale error is up to 3 %,
            # 0.3 m/s²): the long-run mean of |f_B|, in which the zero-mean acceleration of
            # the vehicle averages out.
            norm = math.sqrt(fbx * fbx + fby * fby + fbz * fbz)
            if self._base_g <= 0.0:
                self._base_g = norm
            else:
                self._base_g += dt_s / BASE_GRAVITY_TAU_S * (norm - self._base_g)
            ax, ay, az = self._remove_base_acceleration(
                ax, ay, az, fbx, fby, fbz, raw_roll, raw_pitch
            )
        dt_est = self._screen(ax, ay, az, gx, gy, gz, dt_s)
        if dt_est < 0.0:
            self._ff_rate = None
            return self._hold(motor_angles_rad, dt_s)
        roll, pitch = self.estimator.update(ax, ay, az, gx, gy, gz, dt_est)  # type: ignore[attr-defined]
        est_flags = getattr(self.estimator, "last_flags", 0) & _flags.ESTIMATOR_MASK
        flags = est_flags | (_flags.IMU_INVALID if est_flags & 7 else 0)
        self.est_roll = roll
        self.est_pitch = pitch
        # Euler rates of the base from its (bias-corrected) gyro: exact ZYX kinematics.
        wbx -= getattr(be, "bx", 0.0)
        wby -= getattr(be, "by", 0.0)
        wbz -= getattr(be, "bz", 0.0)
        cr, sr = math.cos(b_roll), math.sin(b_roll)
        cp = math.cos(b_pitch)
        tp = math.sin(b_pitch) / cp if cp > 1e-6 else 0.0
        rr = wbx + tp * (sr * wby + cr * wbz)
        pr = cr * wby - sr * wbz
        started = self._started
        prev = self._ff_rate
        if (
            started
            and prev is not None
            and prev[0] == self.base_roll_rate
            and prev[1] == self.base_pitch_rate
        ):
            # The angular acceleration: the difference of the gyro rates, filtered only if
            # configured (the DLPF already limits its band); the jerk: a filtered difference
            # of that.  Locals: this runs every tick.
            inv_dt = 1.0 / dt_s
            acc_r0 = self.base_roll_acc
            acc_p0 = self.base_pitch_acc
            ar = (rr - prev[0]) * inv_dt
            ap = (pr - prev[1]) * inv_dt
            tau = self.base_acc_tau_s
            if tau > 0.0:
                a = dt_s / (tau + dt_s)
                ar = acc_r0 + a * (ar - acc_r0)
                ap = acc_p0 + a * (ap - acc_p0)
            j = dt_s / (self.base_jerk_tau_s + dt_s)
            jr = self.base_roll_jerk
            jp = self.base_pitch_jerk
            jr += j * ((ar - acc_r0) * inv_dt - jr)
            jp += j * ((ap - acc_p0) * inv_dt - jp)
        else:
            # First tick, or the last tick was not this one's predecessor on the two-IMU
            # path (a fallback or a hold in between): a difference across it would be a
            # spike of K·Δω/dt, so start the differences afresh.
            ar = ap = jr = jp = 0.0
        self.base_roll_acc = ar
        self.base_pitch_acc = ap
        self._ff_rate = (rr, pr)
        self.base_roll_jerk = jr
        self.base_pitch_jerk = jp
        if self.base_blend_tau_s > 0.0:
            # Complementary filter of the two views of the base: the base gyro integrated at
            # high frequency (no accelerometer, so the vehicle's acceleration cannot enter),
            # the platform IMU minus the mechanism at low frequency (which keeps the platform
            # itself level, as feedback would).  The base IMU's own tilt starts it.
            if not started:
                self._blend_roll, self._blend_pitch = b_roll, b_pitch
            cr_roll = self._blend_roll + rr * dt_s
            cr_pitch = self._blend_pitch + pr * dt_s
            if not est_flags & 7:
                inf_roll, inf_pitch = base_tilt_from_platform(
                    roll, pitch, self.mech_roll, self.mech_pitch, self.mech_yaw
                )
                k = dt_s / (self.base_blend_tau_s + dt_s)
                cr_roll += k * (inf_roll - cr_roll)
                cr_pitch += k * (inf_pitch - cr_pitch)
            self._blend_roll = cr_roll
            self._blend_pitch = cr_pitch
            b_roll, b_pitch = cr_roll, cr_pitch
        self.base_roll_rate = rr
        self.base_pitch_rate = pr
        self.base_roll = b_roll
        self.base_pitch = b_pitch
        self._started = True
        T = self.ff_latency_s
        K = self.ff_accel_s2
        J = self.ff_jerk_s3
        p_roll = b_roll + rr * T + ar * K + jr * J  # eq. of config.base_imu.feed_forward_prediction
        p_pitch = b_pitch + pr * T + ap * K + jp * J
        # Every ADAPT_PERIOD_S (the correlation it averages lives below 5 Hz), over the time
        # since the last update.
        self._ff_dt += dt_s
        if self._ff_dt >= ADAPT_PERIOD_S:
            if self.ff_adapt_tau_s > 0.0 and not est_flags & 7:
                self._adapt_feed_forward(b_roll, b_pitch, roll, pitch, self._ff_dt)
            self._ff_dt = 0.0
        g = self.ff_gain
        # Proportional feedback on the platform's remaining tilt, as a correction of the
        # predicted base: the set-point ≈ −base, so +kp·tilt here is −kp·tilt there (the
        # feed-forward alone is open loop through the servos' dead band).
        kp = self.ff_level_kp
        return self._act(
            g[0] * p_roll + g[1] * p_pitch + kp * roll,
            g[2] * p_roll + g[3] * p_pitch + kp * pitch,
            0.0,
            0.0,
            0.0,
            0.0,
            roll,
            pitch,
            motor_angles_rad,
            dt_s,
            flags,
        )

    def _adapt_feed_forward(
        self,
        b_roll: float,
        b_pitch: float,
        roll: float,
        pitch: float,
        dt_s: float,
    ) -> None:
        """Normalised LMS on the feed-forward gain: the platform's remaining tilt (roll,
        pitch, rad, from its IMU) must not correlate with the base's (b_roll, b_pitch, rad).

        With the mechanism commanded to −G·b the platform is left with e = (I − G)·b, so
        G += (dt/τ)·e·bᵀ / P, P the running mean of |b|²/2 (floored at the square of
        ``ff_adapt_min_rad``, so a still base teaches little), converges with time constant
        τ.  It learns the base IMU's scale and cross-axis errors (±3 %, ±2 %) and the
        mechanism's gain error; the prediction cancels the actuator's delay, so the base
        estimate itself is the filtered reference (filtered-x LMS).  Both signals are
        high-passed first (``ADAPT_HIGH_PASS_S``): a static base tilt and a static offset
        are the outer integrator's, not a gain error.  The learned correction stays within
        ``ADAPT_GAIN_LIMIT`` of identity, and a tick the platform could not follow
        (saturated or held) teaches nothing.
        """
        if self.flags & (_flags.SATURATED | _flags.HELD):
            return
        h = dt_s / (ADAPT_HIGH_PASS_S + dt_s)
        st = self._ff_state
        st[0] += h * (b_roll - st[0])
        st[1] += h * (b_pitch - st[1])
        st[2] += h * (roll - st[2])
        st[3] += h * (pitch - st[3])
        xr = b_roll - st[0]
        xp = b_pitch - st[1]
        er = roll - st[2]
        ep = pitch - st[3]
        k = dt_s / self.ff_adapt_tau_s
        p = st[4] + k * (0.5 * (xr * xr + xp * xp) - st[4])
        floor = self.ff_adapt_min_rad * self.ff_adapt_min_rad
        m = k / (p if p > floor else floor)
        g = self.ff_gain
        g0 = g[0] + m * er * xr
        g1 = g[1] + m * er * xp
        g2 = g[2] + m * ep * xr
        g3 = g[3] + m * ep * xp
        c = g0 + g1 + g2 + g3 + p
        if c - c != 0.0:  # a non-finite input: forget this tick, keep what was learned
            st[0] = st[1] = st[2] = st[3] = 0.0
            return
        st[4] = p
        lim = ADAPT_GAIN_LIMIT
        g[0] = 1.0 + lim if g0 > 1.0 + lim else (1.0 - lim if g0 < 1.0 - lim else g0)
        g[1] = lim if g1 > lim else (-lim if g1 < -lim else g1)
        g[2] = lim if g2 > lim else (-lim if g2 < -lim else g2)
        g[3] = 1.0 + lim if g3 > 1.0 + lim else (1.0 - lim if g3 < 1.0 - lim else g3)

    def _remove_base_acceleration(
        self,
        ax: float,
        ay: float,
        az: float,
        fbx: float,
        fby: float,
        fbz: float,
        b_roll: float,
        b_pitch: float,
    ) -> tuple[float, float, float]:
        """Platform specific force minus the base's linear acceleration, in the platform frame."""
        # The long-run |f_B| (step_two_imus), not this tick's, which includes the
        # acceleration; not the nominal g either, which the base IMU's scale error misses.
        g = self._base_g if self._base_g > 0.0 else GRAVITY_M_S2
        cb = math.cos(b_pitch)
        lx = fbx + g * math.sin(b_pitch)
        ly = fby - g * math.sin(b_roll) * cb
        lz = fbz - g * math.cos(b_roll) * cb
        # into the platform frame: R_PBᵀ·l with R_PB = Rz(ψ)·Ry(θ)·Rx(φ) of the mechanism
        cr, sr = math.cos(self.mech_roll), math.sin(self.mech_roll)
        cp, sp = math.cos(self.mech_pitch), math.sin(self.mech_pitch)
        cy, sy = math.cos(self.mech_yaw), math.sin(self.mech_yaw)
        x1 = cy * lx + sy * ly  # Rz(−ψ)
        y1 = -sy * lx + cy * ly
        x2 = cp * x1 - sp * lz  # Ry(−θ)
        z2 = sp * x1 + cp * lz
        y3 = cr * y1 + sr * z2  # Rx(−φ)
        z3 = -sr * y1 + cr * z2
        return ax - x2, ay - y3, az - z3

    def _screen(
        self,
        ax: float,
        ay: float,
        az: float,
        gx: float,
        gy: float,
        gz: float,
        dt_s: float,
        acc_clip_ok: bool = False,
    ) -> float:
        """The dt to give the estimator for this sample, or −1 to skip it.

        Skipped: NaN or inf, beyond any MPU-6050 range, at the configured full scale (a
        clipped reading is no measurement), the very same six values for ``stuck_ticks``
        ticks in a row (a stuck sensor: real noise never repeats), or a gyro jump beyond
        ``jump_gyro_rad_s2`` times the time since the last reading, unless the sample
        before was held (one tick: a spike is dropped, a real step believed one tick late).
        The time of skipped samples is carried over, so the estimator integrates the gyro
        over the whole gap when data comes back; after more than ``stale_gap_s`` the
        estimator restarts in motion instead.  ``acc_clip_ok``: a sample whose only fault is
        an accelerometer axis at full scale is passed on (the caller holds the
        accelerometer, :meth:`step`); either way the |f| gate closes for
        ``acc_clip_hold_s``.
        """
        acc = self.acc_full_scale
        gyr = self.gyro_full_scale
        ok = (
            -acc < ax < acc
            and -acc < ay < acc
            and -acc < az < acc
            and -gyr < gx < gyr
            and -gyr < gy < gyr
            and -gyr < gz < gyr
        )
        if ok:
            l0, l1, l2, l3, l4, l5 = self._last_sample
            if ax == l0 and ay == l1 and az == l2 and gx == l3 and gy == l4 and gz == l5:
                self._same_ticks += 1
                self._same_s += dt_s
                self._jump_held = False
                if self._same_ticks >= self.stuck_ticks:
                    if self._same_ticks == self.stuck_ticks:
                        # The repeats taken before it was recognised were the stuck
                        # sensor too: their time counts as time without data, so the
                        # timeout to home runs from the last real reading.
                        self._gap_s += self._same_s - dt_s
                    ok = False
            else:
                self._same_ticks = 0
                self._same_s = 0.0
                self._last_sample = (ax, ay, az, gx, gy, gz)
                if self._jump_held:
                    # The sample after a held one is taken whatever it is: a real step
                    # persists (this sample confirms it), after a spike it is back near
                    # the one before; either way it is a measurement.
                    self._jump_held = False
                else:
                    # A gyro jump from the last reading beyond what the platform can do
                    # in the time between them (JUMP_GYRO_RAD_S2) is held for one tick:
                    # a spike is then dropped, its time carried over.
                    jg = self.jump_gyro_rad_s2 * (dt_s + self._gap_s)
                    if not (-jg < gx - l3 < jg and -jg < gy - l4 < jg and -jg < gz - l5 < jg):
                        self._jump_held = True
                        ok = False
        if not ok:
            clipped = ax >= acc or ax <= -acc or ay >= acc or ay <= -acc or az >= acc or az <= -acc
            if clipped:  # a knock: the |f| gate closes for acc_clip_hold_s (step())
                self._acc_clip_left_s = self.acc_clip_hold_s
                self._acc_lo2 = math.inf
            p = PLAUSIBLE_ACC_M_S2
            if not (
                clipped
                and acc_clip_ok
                and -p <= ax <= p
                and -p <= ay <= p
                and -p <= az <= p
                and -gyr < gx < gyr
                and -gyr < gy < gyr
                and -gyr < gz < gyr
            ):
                self._gap_s += dt_s
                return -1.0
            # Only the accelerometer is clipped and the caller holds it (step()): the
            # gyro of this sample is a measurement.
        dt = dt_s + self._gap_s
        if dt > self.stale_gap_s:
            # After a long gap the estimate is stale (the gyro saw none of the motion in
            # it): start it afresh from this sample, in motion.
            short = self._gap_s <= self.imu_timeout_s
            self.restart_estimator(KEEP_S if short else 0.0)
            if short and self._coast_fade_s > 0.0:
                self._end_coast()
            self._coast_fade_s = 0.0
            self._started = False
            dt = dt_s
        self._gap_s = 0.0
        return dt

    def _hold(
        self, motor_angles_rad: tuple[float, ...] | None, dt_s: float
    ) -> tuple[float, float, float]:
        """No usable IMU sample: hold the last set-points, then go home after the timeout.

        Nothing is inferred from the held estimate (that would be a loop with no
        measurement in it).  DC motors keep their PIDs running on the held set-points.
        """
        flags = _flags.IMU_INVALID | _flags.HELD
        self._coast_fade_s = 0.0  # held, not coasted (see _end_coast)
        if self._gap_s > self.imu_timeout_s:
            home = self.geometry.home_motor_angle_rad
            self.setpoints = (home, home, home)
            self.cmd_roll = self.cmd_pitch = self.cmd_yaw = 0.0
            self.int_roll = self.int_pitch = 0.0
            flags |= _flags.SAFE_POSE
        if motor_angles_rad is None:
            self._advance_mechanism_model(dt_s)
            self.commands = self.setpoints
        else:
            self._mechanism_from_encoders(motor_angles_rad)
            pids = self.pids
            if pids is not None:
                sp = self.setpoints
                m = motor_angles_rad
                cmd = (
                    pids[0].update(sp[0], m[0], dt_s),
                    pids[1].update(sp[1], m[1], dt_s),
                    pids[2].update(sp[2], m[2], dt_s),
                )
                c = cmd[0] + cmd[1] + cmd[2]
                if c - c == 0.0:
                    self.commands = cmd
        self.flags = flags
        return self.commands

    def _use_latch_model(self, on: bool) -> None:
        """The prediction's settings (T, K, tracker, P term) of the latch model once its frame
        phase is known (``on``), else those the delay + lag model stands in with."""
        if on == self._latch_on:
            return
        t, k, tau, kp = self.latch_prediction if on else self._pre_latch
        self.latency_s = t
        self.prediction_accel_s2 = k
        if tau > 0.0 and self.base_tracker_tau_s <= 0.0:
            # from the filtered differences to the tracker: it starts at the inferred base
            self._trk_roll = self.base_roll
            self._trk_pitch = self.base_pitch
        self.base_tracker_tau_s = tau
        self._trk_dt = 0.0  # the gains follow the time constant
        self.base_level_kp = kp
        self._latch_on = on

    def _advance_mechanism_model(self, dt_s: float) -> None:
        """The servo path: the mechanism model follows the commanded tilt (the latch-aware
        model, if any, without a gyro reading: its frame clock runs on)."""
        lm = self.latch_model
        if lm is None:
            self.mechanism.follow(self.cmd_roll, self.cmd_pitch, self.cmd_yaw, dt_s)
            return
        self._follow_latch(lm, 0.0, 0.0, False, dt_s)

    def _follow_latch(
        self, lm: ServoLatchModel, gx: float, gy: float, have_rate: bool, dt_s: float
    ) -> None:
        """The servo path with the latch model: it follows the motor commands (its frame
        estimate reads the gyro's gx, gy in rad/s if ``have_rate``), and so does the delay +
        lag model; the mechanism tilt is the latch model's while it is trusted (the frame
        phase known, no overrun or restart in the last OFF_PERIOD_HOLD_S), with its
        prediction settings, else the delay + lag model's with theirs.  While trusted the
        delay + lag model's tilt is overwritten each tick, so a fall-back starts from it."""
        lm.follow(
            self.commands, self.cmd_roll, self.cmd_pitch, self.cmd_yaw, gx, gy, have_rate, dt_s
        )
        m = self.mechanism
        m.follow(self.cmd_roll, self.cmd_pitch, self.cmd_yaw, dt_s)
        on = lm.trusted
        if on != self._latch_on:
            if not on:
                self._sw_armed = True
            elif self._sw_armed and self.latch_switch_tau_s > 0.0:
                # Back to the latch model (after its guard or an overrun): bumpless, the tilt
                # the step used so far (the delay + lag model's) minus the latch model's,
                # fading over latch_switch_tau_s (for 5 of them); a step in the mechanism tilt
                # is a step in the inferred base, which the prediction differentiates.
                self._sw_roll = m.roll - lm.roll
                self._sw_pitch = m.pitch - lm.pitch
                self._sw_k = math.exp(-dt_s / self.latch_switch_tau_s)
                self._sw_left = max(1, round(5.0 * self.latch_switch_tau_s / dt_s))
            self._use_latch_model(on)
        if on:
            if self._sw_left > 0:
                self._sw_left -= 1
                k = self._sw_k
                self._sw_roll *= k
                self._sw_pitch *= k
                m.roll = lm.roll + self._sw_roll
                m.pitch = lm.pitch + self._sw_pitch
            else:
                m.roll = lm.roll
                m.pitch = lm.pitch
            m.yaw = lm.yaw

    def _mechanism_from_encoders(self, angles: tuple[float, ...]) -> None:
        """The DC path: the mechanism tilt from the encoders."""
        self.mechanism.from_encoders(
            angles, self.setpoints, self.cmd_roll, self.cmd_pitch, self.cmd_yaw
        )

    @property
    def mech_roll(self) -> float:
        return self.mechanism.roll

    @mech_roll.setter
    def mech_roll(self, value: float) -> None:
        self.mechanism.roll = value

    @property
    def mech_pitch(self) -> float:
        return self.mechanism.pitch

    @mech_pitch.setter
    def mech_pitch(self, value: float) -> None:
        self.mechanism.pitch = value

    @property
    def mech_yaw(self) -> float:
        return self.mechanism.yaw

    @mech_yaw.setter
    def mech_yaw(self, value: float) -> None:
        self.mechanism.yaw = value

    def _act(
        self,
        b_roll: float,
        b_pitch: float,
        b_roll_rate: float,
        b_pitch_rate: float,
        b_roll_acc: float,
        b_pitch_acc: float,
        roll: float,
        pitch: float,
        motor_angles_rad: tuple[float, ...] | None,
        dt_s: float,
        flags: int,
    ) -> tuple[float, float, float]:
        """Set-point from the base (predicted over the latency) + outer PI → IK → PIDs."""
        # Prediction over the actuator latency: b + T·ḃ + K·b̈ (K = τ·D inverts a delay D
        # followed by a lag τ to second order).
        T = self.latency_s
        K = self.prediction_accel_s2
        pred_roll = b_roll + b_roll_rate * T + b_roll_acc * K
        pred_pitch = b_pitch + b_pitch_rate * T + b_pitch_acc * K
        check = pred_roll + pred_pitch + roll + pitch
        if check - check != 0.0:  # an overflow upstream: never let it reach the IK
            self.flags = flags | _flags.HELD
            return self.commands

        # Outer PI on the remaining tilt, eqs. (1)-(2): e = init − measured (the estimator
        # already removed the calibrated init offsets, so the target is 0).
        e_roll = -roll
        e_pitch = -pitch
        lim = self.level_integral_max
        ir = self.int_roll + self.level_ki * e_roll * dt_s
        ip = self.int_pitch + self.level_ki * e_pitch * dt_s
        self.int_roll = lim if ir > lim else (-lim if ir < -lim else ir)
        self.int_pitch = lim if ip > lim else (-lim if ip < -lim else ip)

        if self.levelling == LEVELLING_EXACT:
            want_roll, want_pitch = mechanism_tilt_for_level(pred_roll, pred_pitch, self.cmd_yaw)
        else:
            want_roll, want_pitch = -pred_roll, -pred_pitch
        want_roll += self.level_kp * e_roll + self.int_roll
        want_pitch += self.level_kp * e_pitch + self.int_pitch

        # Within reach (the usual tick): the IK directly; else the saturation path.
        angles = None
        m = self.max_tilt_rad
        if want_roll * want_roll + want_pitch * want_pitch <= m * m:  # (False for NaN)
            try:
                t0, t1, t2, yaw = motor_angles_and_yaw(
                    self.geometry, want_roll, want_pitch, self.heave_m
                )
            except UnreachablePoseError:
                pass
            else:
                self.cmd_roll = want_roll
                self.cmd_pitch = want_pitch
                self.cmd_yaw = yaw
                angles = (t0, t1, t2)
        if angles is None:
            angles, flags = self._reachable(want_roll, want_pitch, flags)
            if angles is None:
                self.flags = flags | _flags.HELD
                return self.commands
            t0, t1, t2 = angles
        self.setpoints = angles
        pids = self.pids
        if pids is None:
            cmd = angles
        else:
            meas = motor_angles_rad if motor_angles_rad is not None else angles
            cmd = (
                pids[0].update(t0, meas[0], dt_s),
                pids[1].update(t1, meas[1], dt_s),
                pids[2].update(t2, meas[2], dt_s),
            )
        s = cmd[0] + cmd[1] + cmd[2]
        if s - s != 0.0:  # NaN or inf anywhere: never pass it on
            self.flags = flags | _flags.HELD
            return self.commands
        self.commands = cmd
        self.flags = flags
        return cmd

    def _reachable(
        self, roll: float, pitch: float, flags: int
    ) -> tuple[tuple[float, float, float] | None, int]:
        """IK of the wanted tilt, or of the nearest reachable tilt in the same direction."""
        geom = self.geometry
        tilt2 = roll * roll + pitch * pitch
        if tilt2 - tilt2 != 0.0:
            return None, flags
        if tilt2 > self.max_tilt_rad * self.max_tilt_rad:
            scale = self.max_tilt_rad / math.sqrt(tilt2)
            roll *= scale
            pitch *= scale
            flags |= _flags.SATURATED
        try:
            t0, t1, t2, yaw = motor_angles_and_yaw(geom, roll, pitch, self.heave_m)
        except UnreachablePoseError:
            flags |= _flags.SATURATED
            lo, hi = 0.0, 1.0
            best = None
            for _ in range(_SAT_BISECTIONS):
                mid = 0.5 * (lo + hi)
                try:
                    sol = motor_angles_and_yaw(geom, roll * mid, pitch * mid, self.heave_m)
                except UnreachablePoseError:
                    hi = mid
                    continue
                lo = mid
                best = sol
            if best is None:
                try:
                    best = motor_angles_and_yaw(geom, 0.0, 0.0, self.heave_m)
                except UnreachablePoseError:
                    return None, flags
                lo = 0.0
            t0, t1, t2, yaw = best
            roll *= lo
            pitch *= lo
        self.cmd_roll = roll
        self.cmd_pitch = pitch
        self.cmd_yaw = yaw
        return (t0, t1, t2), flags

    def coast(
        self,
        dt_s: float,
        motor_angles_rad: tuple[float, ...] | None = None,
        rate_fade_s: float = 0.1,
    ) -> tuple[float, float, float]:
        """One tick without an IMU sample (a failed or rejected read on the rig): keep
        commanding on the step's own prediction of the base instead of freezing.

        ``dt_s`` (s, 0 < dt_s < 1): time since the last call of any step method;
        ``motor_angles_rad``: measured motor angles (rad, DC motors with encoders) or None
        (servos); ``rate_fade_s`` (s, > 0): time constant with which the base rate and
        acceleration are faded out.  Returns the three motor commands, as :meth:`step` does.

        The last inferred (or, with a base IMU, measured) base attitude b₀, its rate ḃ₀
        and its acceleration b̈₀ (with ``coast_own_tracker`` on and servos, those of the
        coast's own faster tracker: :meth:`_coast_track`, :meth:`_coast_motion`) are
        extrapolated over the time g without data, the rate and the acceleration each
        fading as e^(−t/τ) (:meth:`_coast_terms`):
        b(g) = b₀ + ḃ₀·τ·(1 − e^(−g/τ)) + b̈₀·τ·(g − τ·(1 − e^(−g/τ))),
        ḃ(g) = ḃ₀·e^(−g/τ) + b̈₀·τ·(1 − e^(−g/τ)) (a pure function of the gap, so the
        state the next sample is differentiated against stays the measured one).  That
        set-point goes through the same prediction over the latency, IK, saturation and
        PIDs as :meth:`step` (the ``_act`` path: no NaN, nothing beyond the motor limits,
        SATURATED as elsewhere); the outer PI is frozen (no measured tilt to act on), the
        prediction's acceleration term dropped (it measured worse, docs/faults.md D5).
        The time counts as time without data exactly as a skipped sample's does, so the
        next sample restarts the estimator after ``stale_gap_s`` (the base rate and
        acceleration then continue from ḃ(g), b̈₀·e^(−g/τ): :meth:`_end_coast`) and the
        home pose follows after ``imu_timeout_s`` (``_hold``).  Before the first sample
        there is nothing to extrapolate: the set-points are held.  Flags: IMU_INVALID (no
        sample this tick), plus those of the command path.
        """
        if not (0.0 < dt_s < 1.0) or not (rate_fade_s > 0.0):
            self.flags = _flags.HELD | _flags.IMU_INVALID
            return self.commands
        self._gap_s += dt_s
        if not self._started or self._gap_s > self.imu_timeout_s:
            return self._hold(motor_angles_rad, dt_s)
        if motor_angles_rad is None:
            self._advance_mechanism_model(dt_s)
        else:
            self._mechanism_from_encoders(motor_angles_rad)
        self._coast_fade_s = rate_fade_s
        fade, reach, reach2 = self._coast_terms(self._gap_s, rate_fade_s)
        rr, pr, ar, ap = self._coast_motion()
        return self._act(
            self.base_roll + rr * reach + ar * reach2,
            self.base_pitch + pr * reach + ap * reach2,
            rr * fade + ar * reach,
            pr * fade + ap * reach,
            0.0,
            0.0,
            0.0,
            0.0,
            motor_angles_rad,
            dt_s,
            _flags.IMU_INVALID,
        )

    @staticmethod
    def _coast_terms(g_s: float, tau_s: float) -> tuple[float, float, float]:
        """The fading extrapolation of :meth:`coast` after ``g_s`` (s) without data, time
        constant ``tau_s`` (s, > 0): (e^(−g/τ), ∫₀^g e^(−t/τ) dt in s, ∫₀^g ∫₀^t e^(−u/τ)
        du dt in s²): the rate's factor in ḃ; the rate's in b and the acceleration's in ḃ;
        the acceleration's in b."""
        fade = math.exp(-g_s / tau_s)
        reach = tau_s * (1.0 - fade)
        return fade, reach, tau_s * (g_s - reach)

    def _end_coast(self) -> None:
        """The first sample after a coasted gap that restarts the estimator: the base rate
        and acceleration go on from the coast's extrapolation at the gap's end (ḃ(g) and
        b̈₀·e^(−g/τ), :meth:`coast`) instead of their values from before the gap.  The next
        samples' differences are filtered from there; the pre-gap rate (up to 70°/s on
        the vehicle scenario) would otherwise enter the prediction over the latency for
        several of the filter's time constants (docs/faults.md D5)."""
        fade, reach, _ = self._coast_terms(self._gap_s, self._coast_fade_s)
        rr, pr, ar, ap = self._coast_motion()
        # Both trackers go on from the extrapolation (the coast tracker's own state too).
        self.base_roll_rate = self.coast_roll_rate = rr * fade + ar * reach
        self.base_pitch_rate = self.coast_pitch_rate = pr * fade + ap * reach
        self.base_roll_acc = self.coast_roll_acc = ar * fade
        self.base_pitch_acc = self.coast_pitch_acc = ap * fade

    def catch_up(
        self,
        samples: list[tuple[float, float, float, float, float, float]],
        dt_s: float,
        gap_s: float,
        mechanism: list[tuple[float, float, float]] | None = None,
    ) -> int:
        """Hand the estimator the samples a gap left out (the MPU-6050's FIFO, read after
        it), so that the attitude through the gap is measured instead of extrapolated.

        ``samples``: the missed IMU samples in order, oldest first, each (ax, ay, az m/s²,
        gx, gy, gz rad/s, sensor frame), ``dt_s`` (s) apart, the first ``dt_s`` after the
        last sample the estimator had; ``gap_s`` (s, any sign): how long before the
        caller's last call of a step method (:meth:`step`, :meth:`coast`, ...) the last of
        them was taken, minus, if the next call is :meth:`step`, how long before that
        call's time its own sample was taken (so the next call's ``dt_s`` + ``gap_s`` is
        the time from the last of these samples to the next one, or to now for
        :meth:`coast`); ``mechanism``: the mechanism model's (roll, pitch, yaw) in rad at
        each sample's time (what the commands actually sent, the coasted ones included,
        did to it), or None to use its present pose for all.  Returns how many samples
        reached the estimator.  It may be called several times in a row (a long drain
        with coasted commands in between).  With no samples it only sets the time without
        data: the last sample the estimator had was taken ``gap_s`` (s, ≥ 0) before the
        last call (a step on a sample older than the step's time).

        Each sample is screened (:meth:`_screen`: NaN, range, stuck, gyro jump, the |f|
        gate of :meth:`step`), updates the estimator with its own dt, and the base is
        inferred from it and the mechanism at that time and differentiated exactly as in
        :meth:`step`; no command is computed and the mechanism model is not stepped (it
        already followed the commands sent in the gap).  The coast is over: the next
        :meth:`step` differentiates from the last caught-up base and, when the samples
        were good, does not restart the estimator (the gap is no longer a gap).  A gap
        beyond ``imu_timeout_s`` (the home pose was commanded) or bad ``dt_s`` /
        ``gap_s`` are not caught up (returns 0, nothing changed).
        """
        if not (0.0 < dt_s < 1.0) or not (-1.0 < gap_s < 1.0):
            return 0
        if self._gap_s > self.imu_timeout_s:
            return 0
        if not samples:
            if gap_s >= 0.0:
                self._gap_s = gap_s
            return 0
        self._coast_fade_s = 0.0
        self._gap_s = 0.0
        here = (self.mech_roll, self.mech_pitch, self.mech_yaw)
        used = 0
        for i, s in enumerate(samples):
            ax, ay, az, gx, gy, gz = s[0], s[1], s[2], s[3], s[4], s[5]
            dt_est = self._screen(ax, ay, az, gx, gy, gz, dt_s, True)
            if dt_est < 0.0:
                continue
            n2 = ax * ax + ay * ay + az * az
            if self._acc_lo2 < n2 < self._acc_gate_hi2:
                self._acc = (ax, ay, az)
            else:  # the knock rule of step(): hold the accelerometer, use the gyro
                ax, ay, az = self._knock(dt_s)
            roll, pitch = self.estimator.update(ax, ay, az, gx, gy, gz, dt_est)  # type: ignore[attr-defined]
            used += 1
            self.est_roll = roll
            self.est_pitch = pitch
            m = mechanism[i] if mechanism is not None and i < len(mechanism) else here
            if self.levelling == LEVELLING_EXACT:
                b_roll, b_pitch = base_tilt_from_platform(roll, pitch, m[0], m[1], m[2])
            else:
                b_roll = roll - m[0]
                b_pitch = pitch - m[1]
            if b_roll - b_roll != 0.0 or b_pitch - b_pitch != 0.0:
                continue  # never let a non-finite base into the differences
            self._update_base(b_roll, b_pitch, dt_est)
        # Time without data from here on: the skipped samples' (above) plus gap_s, so the
        # next call's dt_s + gap is the time since the last sample the estimator had.
        self._gap_s += gap_s
        return used
