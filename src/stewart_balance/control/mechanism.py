"""Where the mechanism is: its tilt as the control step believes it (per-tick core).

Hobby servos report no angle, so a model stands in: the commanded tilt through a pure
delay, then a first-order lag, slew-limited to the servos' top speed and, optionally,
not moving at all within their dead band.  DC motors have encoders: the tilt comes from
the measured motor angles by one linearised FK step around the commanded pose.
Plain ``math``.
"""

import math

from stewart_balance.errors import ConfigError, UnreachablePoseError
from stewart_balance.kinematics.geometry import Geometry
from stewart_balance.kinematics.ik import motor_angles_and_yaw

JACOBIAN_REFRESH_TICKS = 16
# The refresh's IK calls (the pose and one step along each of heave, roll, pitch) are
# spread over the last JACOBIAN_PROBES ticks of each period, one per tick, so that no
# tick pays for all four (it set the DC step's p99).
JACOBIAN_PROBES = 4
# The difference step (rad for roll and pitch, m for heave).  Large on purpose: a
# difference quotient carries the IK's rounding divided by the step, and the encoder
# path feeds J⁻¹ back into the next command, so with 1e-6 an ulp of libm difference
# (CPython against MicroPython) grew to 1e-8 V in the DC commands.  With 1e-3 the
# rounding term is 1e-13 relative and the truncation error (first order in the step)
# 1e-3 relative, ten times below the linearisation's own second-order error at a
# typical 0.01 rad tracking error.  Each step points towards home, which is always
# inside the workspace, so a pose at the reach limit still gets its J.
_JAC_STEP = 1e-3


def jacobian_probe(roll: float, pitch: float, heave_m: float, k: int) -> tuple[float, float, float]:
    """The pose (roll, pitch, heave) of the k-th IK call of the Jacobian at a pose: k = 0
    the pose itself, 1, 2, 3 one step of heave, roll, pitch towards home (see _JAC_STEP)."""
    if k == 1:
        return roll, pitch, heave_m + (-_JAC_STEP if heave_m > 0.0 else _JAC_STEP)
    if k == 2:
        return roll + (-_JAC_STEP if roll > 0.0 else _JAC_STEP), pitch, heave_m
    if k == 3:
        return roll, pitch + (-_JAC_STEP if pitch > 0.0 else _JAC_STEP), heave_m
    return roll, pitch, heave_m


def inverse_from_probes(
    t0: tuple[float, ...],
    th: tuple[float, ...],
    tr: tuple[float, ...],
    tp: tuple[float, ...],
    roll: float,
    pitch: float,
    heave_m: float,
) -> tuple[tuple[float, ...], ...] | None:
    """(∂θ/∂(heave, roll, pitch))⁻¹ at (roll, pitch, heave_m) from the motor angles of its
    four :func:`jacobian_probe` poses (one-sided differences); None if singular."""
    ih = 1.0 / (-_JAC_STEP if heave_m > 0.0 else _JAC_STEP)
    ir = 1.0 / (-_JAC_STEP if roll > 0.0 else _JAC_STEP)
    ip = 1.0 / (-_JAC_STEP if pitch > 0.0 else _JAC_STEP)
    # J's rows (legs) over its columns (heave, roll, pitch), written out over scalars.
    a00 = (th[0] - t0[0]) * ih
    a01 = (tr[0] - t0[0]) * ir
    a02 = (tp[0] - t0[0]) * ip
    a10 = (th[1] - t0[1]) * ih
    a11 = (tr[1] - t0[1]) * ir
    a12 = (tp[1] - t0[1]) * ip
    a20 = (th[2] - t0[2]) * ih
    a21 = (tr[2] - t0[2]) * ir
    a22 = (tp[2] - t0[2]) * ip
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    if abs(det) < 1e-12:
        return None
    r = 1.0 / det
    return (
        (c00 * r, (a02 * a21 - a01 * a22) * r, (a01 * a12 - a02 * a11) * r),
        (c01 * r, (a00 * a22 - a02 * a20) * r, (a02 * a10 - a00 * a12) * r),
        (c02 * r, (a01 * a20 - a00 * a21) * r, (a00 * a11 - a01 * a10) * r),
    )


def inverse_leg_jacobian(
    geom: Geometry, roll: float, pitch: float, heave_m: float
) -> tuple[tuple[float, ...], ...] | None:
    """(∂θ/∂(heave, roll, pitch))⁻¹ by one-sided differences of the exact IK, each step
    towards home (see _JAC_STEP); None if singular or unreachable."""
    try:
        t = [
            motor_angles_and_yaw(geom, *jacobian_probe(roll, pitch, heave_m, k))
            for k in range(JACOBIAN_PROBES)
        ]
    except UnreachablePoseError:
        return None
    return inverse_from_probes(t[0], t[1], t[2], t[3], roll, pitch, heave_m)


class MechanismEstimate:
    """The mechanism's tilt (``roll``, ``pitch``, ``yaw`` in rad, platform in the base frame).

    Parameters: ``geometry``; ``heave_m`` operating heave (m); ``delay_ticks`` pure delay
    of the command model (ticks); ``tau_s`` its lag (s); ``rate_max`` top tilt rate (rad/s);
    ``dead_band`` tilt change within which the model does not move (rad).
    """

    __slots__ = (
        "geometry",
        "heave_m",
        "delay_ticks",
        "tau_s",
        "rate_max",
        "dead_band",
        "roll",
        "pitch",
        "yaw",
        "_ring",
        "_ring_i",
        "_dt0",
        "_slots",
        "_jinv",
        "_jinv_age",
        "_jac_pose",
        "_jac_probes",
    )

    def __init__(
        self,
        geometry: Geometry,
        heave_m: float = 0.0,
        delay_ticks: int = 0,
        tau_s: float = 0.03,
        rate_max: float = math.inf,
        dead_band: float = 0.0,
    ) -> None:
        self.geometry = geometry
        self.heave_m = heave_m
        self.delay_ticks = max(0, int(delay_ticks))
        self.tau_s = tau_s
        self.rate_max = rate_max
        self.dead_band = dead_band
        self.reset()

    def reset(self) -> None:
        """Level, with nothing in the delay line."""
        self.roll = 0.0
        self.pitch = 0.0
        self.yaw = 0.0
        self._ring = [(0.0, 0.0, 0.0)] * (self.delay_ticks + 1)
        self._ring_i = 0
        self._dt0 = 0.0  # the tick the delay was given in: the first one (the period)
        self._slots = 0.0  # delay-line slots a longer tick owes, in ticks of _dt0
        self._jinv: tuple[tuple[float, ...], ...] | None = None
        self._jinv_age = 0
        self._jac_pose = (0.0, 0.0)  # the pose the refresh in progress is taken at
        self._jac_probes: list[tuple[float, ...] | None] = [None] * JACOBIAN_PROBES

    def follow(self, cmd_roll: float, cmd_pitch: float, cmd_yaw: float, dt_s: float) -> None:
        """Advance the command model by dt_s with the latest commanded tilt (rad)."""
        ring = self._ring
        i = self._ring_i
        delayed = ring[i]
        cmd = (cmd_roll, cmd_pitch, cmd_yaw)
        ring[i] = cmd
        self._ring_i = (i + 1) % len(ring)
        if dt_s != self._dt0:
            self._advance_slots(cmd, dt_s)
        k = dt_s / (self.tau_s + dt_s)
        er = delayed[0] - self.roll
        ep = delayed[1] - self.pitch
        db = self.dead_band
        if er * er + ep * ep <= db * db:
            # Inside the servo's dead band it does not move at all: neither does the model.
            er = ep = 0.0
        dr = k * er
        dp = k * ep
        # Large moves are slew-limited (a servo at its top speed), not exponential.
        step_max = self.rate_max * dt_s
        d2 = dr * dr + dp * dp
        if d2 > step_max * step_max:
            scale = step_max / math.sqrt(d2)
            dr *= scale
            dp *= scale
        self.roll += dr
        self.pitch += dp
        self.yaw += k * (delayed[2] - self.yaw)

    def _advance_slots(self, cmd: tuple[float, float, float], dt_s: float) -> None:
        """Keep the delay line in seconds when a tick is not the period (docs/faults.md D4).

        The line has one slot per tick of the first ``dt_s`` seen (the loop period); a
        tick k periods long moves it on k slots (the command repeated: it was in force
        all that time), with fractions carried to the next ticks, so a slower loop
        (overruns) sees the same delay in seconds, not a longer one.
        """
        if not dt_s > 0.0:  # a held tick (no encoder reading): no time passed
            return
        if self._dt0 == 0.0:
            self._dt0 = dt_s
            return
        # (shorter ticks leave a debt, bounded to one slot: clock jitter averages out)
        slots = max(-1.0, self._slots + dt_s / self._dt0 - 1.0)  # one slot already taken
        ring = self._ring
        n = len(ring)
        i = self._ring_i
        if slots >= n:  # the whole line is this command now; no debt beyond it
            slots = float(n) + slots % 1.0
        while slots >= 1.0:
            ring[i] = cmd
            i = (i + 1) % n
            slots -= 1.0
        self._ring_i = i
        self._slots = slots

    def from_encoders(
        self,
        angles: tuple[float, ...],
        setpoints: tuple[float, ...],
        cmd_roll: float,
        cmd_pitch: float,
        cmd_yaw: float,
    ) -> None:
        """Tilt from measured motor angles: one linearised FK step.

        tilt ≈ commanded tilt + J⁻¹·(θ_measured − θ_commanded), J = ∂θ/∂(heave, roll,
        pitch) at the commanded pose, refreshed every JACOBIAN_REFRESH_TICKS ticks (it
        changes slowly); the error is second order in the tracking error.  A NaN reading or
        a singular J falls back to the command model for this tick.
        """
        d0 = angles[0] - setpoints[0]
        d1 = angles[1] - setpoints[1]
        d2 = angles[2] - setpoints[2]
        s = d0 + d1 + d2
        if s - s != 0.0:
            self.follow(cmd_roll, cmd_pitch, cmd_yaw, 0.0)
            return
        if self._jinv is None:  # nothing to use meanwhile: all four probes now
            self._jinv = inverse_leg_jacobian(self.geometry, cmd_roll, cmd_pitch, self.heave_m)
            self._jinv_age = 0
        elif self._jinv_age >= JACOBIAN_REFRESH_TICKS - JACOBIAN_PROBES:
            self._refresh_step(cmd_roll, cmd_pitch)
        self._jinv_age += 1
        ji = self._jinv
        if ji is None:
            self.follow(cmd_roll, cmd_pitch, cmd_yaw, 0.0)
            return
        self.roll = cmd_roll + ji[1][0] * d0 + ji[1][1] * d1 + ji[1][2] * d2
        self.pitch = cmd_pitch + ji[2][0] * d0 + ji[2][1] * d1 + ji[2][2] * d2
        self.yaw = cmd_yaw

    def _refresh_step(self, cmd_roll: float, cmd_pitch: float) -> None:
        """One probe of the Jacobian refresh in progress (the k-th of JACOBIAN_PROBES, at
        the pose commanded when it began); after the last, the new J⁻¹ replaces the old.
        An unreachable probe leaves None, and the next tick takes all four at once."""
        k = self._jinv_age - (JACOBIAN_REFRESH_TICKS - JACOBIAN_PROBES)
        if k == 0:
            self._jac_pose = (cmd_roll, cmd_pitch)
        roll, pitch = self._jac_pose
        probes = self._jac_probes
        try:
            probes[k] = motor_angles_and_yaw(
                self.geometry, *jacobian_probe(roll, pitch, self.heave_m, k)
            )
        except UnreachablePoseError:
            probes[k] = None
        if k < JACOBIAN_PROBES - 1:
            return
        t0, th, tr, tp = probes
        if t0 is None or th is None or tr is None or tp is None:
            self._jinv = None
        else:
            self._jinv = inverse_from_probes(t0, th, tr, tp, roll, pitch, self.heave_m)
        self._jinv_age = -1  # the caller's increment starts the next period at 0


# The frame-phase statistic of one sample is clipped to this many times its running mean
# (FramePhaseEstimate._detect): on `vehicle` a latch's jump is 2-5 times the mean, the
# first second difference after a knock hundreds of times.
SPIKE_CLIP = 20.0


class FramePhaseEstimate:
    """Where in its PWM frame the servos latch a new command, estimated from the gyro.

    One PWM generator drives the three servos, so at a frame boundary all three get a new
    command at once and their drive changes in a step: the platform's angular acceleration
    jumps.  The statistic x = (Δ²gx)² + (Δ²gy)² (second differences of the platform gyro
    rate, rad/s; squared, the jumps stand out of the noise: contrast 0.4 against 0.15 with
    absolute values on `vehicle`) therefore carries a component at the frame rate whose
    phase is the latch's.  A lock-in detector measures it: Z ← Z + a·(x·e^{iθ} − Z),
    θ = 2π·φ/P, φ our own clock modulo the frame period P, a = dt/(``forget_s`` + dt); the
    latch is at φ = arg(Z)·P/2π − ``lag_s`` − dt (the detection lag: one tick of the
    differences, and the sensor's, ``lag_s``: the DLPF's group delay).  Contrast
    = |Z| / mean(x): 1 for a pure impulse train at the frame rate, about 0.1 for noise
    over the forgetting time.  Once per frame the phase is taken if the contrast is at
    least ``min_contrast`` and ``settle_s`` of gyro data have been seen; ``locked`` is True
    from the first phase taken on (until :meth:`reset`): later frames of low contrast (a
    still base: the servos rest in their dead band, nothing shows the latch) keep the last
    phase.

    The PCA9685's oscillator is not our clock (±several %): with ``period_gain`` > 0 the
    period is estimated as well, a frequency-locked loop on the drift of arg(Z) from one
    frame to the next, P ← P·(1 + g·Δψ/2π), kept within ±``period_tolerance`` of the
    nominal ``period_s``.  Parameters in s (``period_s`` > 0, ``forget_s`` > 0, ``lag_s``,
    ``settle_s`` >= 0), ``min_contrast`` in [0, 1], ``period_gain`` >= 0 (per frame),
    ``period_tolerance`` (fraction).  ``known_phase_s`` >= 0 fixes the latch at that clock
    phase instead (a generator synchronised to the loop; tests): locked, no estimate.
    """

    __slots__ = (
        "period_s",
        "forget_s",
        "lag_s",
        "min_contrast",
        "period_gain",
        "period_tolerance",
        "known_phase_s",
        "settle_s",
        "period_est_s",
        "clock_s",
        "latch_s",
        "locked",
        "contrast",
        "_zr",
        "_zi",
        "_mean",
        "_g1x",
        "_g1y",
        "_d1x",
        "_d1y",
        "_n",
        "_psi",
        "_seen_s",
        "_cos",
        "_sin",
        "_rot",
    )

    def __init__(
        self,
        period_s: float = 0.020,
        forget_s: float = 0.5,
        lag_s: float = 0.0,
        min_contrast: float = 0.2,
        period_gain: float = 0.0,
        period_tolerance: float = 0.1,
        known_phase_s: float = -1.0,
        settle_s: float = 1.0,
    ) -> None:
        self.period_s = period_s
        self.settle_s = settle_s
        self.forget_s = forget_s
        self.lag_s = lag_s
        self.min_contrast = min_contrast
        self.period_gain = period_gain
        self.period_tolerance = period_tolerance
        self.known_phase_s = known_phase_s
        self.reset()

    def reset(self) -> None:
        """Nothing seen yet: not locked, the nominal period, the clock at 0."""
        self.period_est_s = self.period_s
        self.clock_s = 0.0
        self.latch_s = 0.0
        self.locked = False
        self.contrast = 0.0
        if self.known_phase_s >= 0.0:
            self.latch_s = self.known_phase_s % self.period_s
            self.locked = True
            self.contrast = 1.0
        self._zr = 0.0
        self._zi = 0.0
        self._mean = 0.0
        self._g1x = 0.0
        self._g1y = 0.0
        self._d1x = 0.0
        self._d1y = 0.0
        self._n = 0
        self._psi = 0.0
        self._seen_s = 0.0
        self._cos = 1.0
        self._sin = 0.0
        self._rot = (1.0, 0.0, 0.0)

    def advance(self, gx: float, gy: float, have_rate: bool, dt_s: float) -> float:
        """Move the clock on by dt_s (s); with ``have_rate`` take the gyro's x and y rate
        (rad/s, the platform frame) into the statistic.  If the (estimated) latch falls in
        the interval just past, [clock − dt_s, clock): the share of the interval after it,
        in (0, 1]; else 0.  Not locked: 1 (every tick latches)."""
        p = self.period_est_s
        start = self.clock_s
        clock = start + dt_s
        wrapped = clock >= p
        if wrapped:
            clock -= p
            if clock >= p:
                clock %= p
        self.clock_s = clock
        if self.known_phase_s < 0.0:
            self._detect(gx, gy, have_rate, clock, wrapped, dt_s)
        if not self.locked:
            return 1.0
        d = self.latch_s - start
        if d < 0.0:
            d += p
        return (dt_s - d) / dt_s if d < dt_s else 0.0

    def _detect(
        self, gx: float, gy: float, have_rate: bool, clock: float, wrapped: bool, dt_s: float
    ) -> None:
        """The lock-in detector and the frequency loop (see the class docstring)."""
        # The phasor e^{iθ}: by one rotation per tick while the tick and the period are
        # constant (cos and sin once per frame, which also removes the rounding drift).
        rot = self._rot
        if rot[0] != dt_s:
            # A tick of another length (an overrun): differences across it are no second
            # difference of the rate; the chain starts again from this sample.
            self._n = 0
        if wrapped or rot[0] != dt_s:
            th = 2.0 * math.pi * clock / self.period_est_s
            c = math.cos(th)
            s = math.sin(th)
            w = 2.0 * math.pi * dt_s / self.period_est_s
            self._rot = (dt_s, math.cos(w), math.sin(w))
        else:
            c0 = self._cos
            s0 = self._sin
            c = c0 * rot[1] - s0 * rot[2]
            s = s0 * rot[1] + c0 * rot[2]
        self._cos = c
        self._sin = s
        if not have_rate:
            self._n = 0
            return
        n = self._n
        d1x = gx - self._g1x
        d1y = gy - self._g1y
        self._g1x = gx
        self._g1y = gy
        if n < 2:  # no second difference yet
            self._d1x = d1x
            self._d1y = d1y
            self._n = n + 1
            return
        ex = d1x - self._d1x
        ey = d1y - self._d1y
        x = ex * ex + ey * ey
        self._d1x = d1x
        self._d1y = d1y
        a = dt_s / (self.forget_s + dt_s)
        # One knock or glitch would otherwise be the whole statistic for a while (a single
        # impulse has contrast 1, at its own phase): no sample counts for more than
        # SPIKE_CLIP times the running mean.
        m = self._mean
        if x > SPIKE_CLIP * m and m > 0.0:
            x = SPIKE_CLIP * m
        zr = self._zr + a * (x * c - self._zr)
        zi = self._zi + a * (x * s - self._zi)
        m += a * (x - m)
        self._zr = zr
        self._zi = zi
        self._mean = m
        if not wrapped:
            return
        # Once per frame: the phase, the contrast and the period.  The period follows the
        # phase's drift from the last frame, the phase is taken, only while the contrast
        # holds (on a still base the servos rest in their dead band and nothing shows the
        # latch: the last period and phase are kept; the noise's phase would walk them).
        z2 = zr * zr + zi * zi
        contrast = math.sqrt(z2) / m if m > 0.0 else 0.0
        self.contrast = contrast
        psi = math.atan2(zi, zr)
        dpsi = psi - self._psi
        self._psi = psi
        p = self.period_est_s
        g = self.period_gain
        if g > 0.0 and contrast >= self.min_contrast:
            if dpsi > math.pi:
                dpsi -= 2.0 * math.pi
            elif dpsi < -math.pi:
                dpsi += 2.0 * math.pi
            tol = self.period_tolerance * self.period_s
            p *= 1.0 + g * dpsi / (2.0 * math.pi)
            p = min(self.period_s + tol, max(self.period_s - tol, p))
            self.period_est_s = p
        if contrast < self.min_contrast:
            return
        self._seen_s += p  # a frame in which the latch showed
        if self._seen_s < self.settle_s:
            return
        # The second difference at a tick weighs the jump by its share of the last two
        # ticks: its phase is one tick after the jump's, and the sensor's lag after that.
        latch = psi * p / (2.0 * math.pi) - self.lag_s - dt_s
        self.latch_s = latch % p
        self.locked = True


def _servo_tick(
    c: float,
    th: float,
    w: float,
    db: float,
    kp: float,
    tau0: float,
    tc: float,
    decay: float,
    inv_damp: float,
    half_dt: float,
) -> tuple[float, float]:
    """One servo over one tick (ServoLatchModel.follow): target ``c``, angle ``th`` (rad),
    speed ``w`` (rad/s) → (angle, speed) at its end.  Dead band ``db`` (rad), P gain
    ``kp`` (1/rad), τ0 and Coulomb friction τc (N·m), the speed's decay over the tick and
    1/(τ0/ω0 + b) (rad/(N·m·s)), half the tick (s)."""
    e = c - th
    duty = kp * e if (e > db or e < -db) else 0.0
    if duty > 1.0:
        duty = 1.0
    elif duty < -1.0:
        duty = -1.0
    # J·dω/dt = τ0·duty − τc·sgn ω − (τ0/ω0 + b)·ω: exact over the tick for the duty held
    # (the speed's time constant, 13 ms, is not many ticks); the angle by the trapezoid.
    drive = tau0 * duty
    w_new = w
    if w > 0.0 or (w == 0.0 and drive > tc):
        w_end = (drive - tc) * inv_damp
        w_new = w_end + (w - w_end) * decay
        if w_new < 0.0:
            w_new = 0.0  # Coulomb friction stops it; it does not reverse it
    elif w < 0.0 or drive < -tc:
        w_end = (drive + tc) * inv_damp
        w_new = w_end + (w - w_end) * decay
        if w_new > 0.0:
            w_new = 0.0
    return th + half_dt * (w + w_new), w_new


# After a tick longer or shorter than the period by more than 1 %, and after a reset, the
# latch model is not trusted for this long (s; ServoLatchModel.follow): the fault matrix's
# sustained overrun left the 3° band with it (4.0°), inside it with the delay + lag model
# (0.7°); after the safe pose its prediction restarted with a 5° swing.
OFF_PERIOD_HOLD_S = 0.5


class ServoLatchModel:
    """Three servos as the control step believes them: latched commands, then each servo's
    own loop (per motor, one integration step per tick).

    At each (estimated) frame boundary the three motor commands of the last tick are
    latched; then, as actuators/servo.py models the servo (docs/motors.md): no drive inside
    the dead band ±``dead_band_rad`` of position error, duty = e/``proportional_band_rad``
    within ±1 beyond it, motor torque τ0·(duty − ω/ω0) within ±τ0 (τ0, ω0 from the
    datasheet's stall torque ``stall_torque_nm`` and no-load speed ``no_load_speed_rad_s``
    after the friction), viscous ``viscous_nms_rad`` and Coulomb ``coulomb_nm`` friction on
    the output-side inertia ``inertia_kgm2``; one step per tick, exact for the speed with
    the duty held over the tick (the speed's time constant J/(τ0/ω0 + b) is 13 ms, the P
    loop's ω_n ≈ 55 rad/s: ω_n·dt ≈ 0.11 at 500 Hz), the angle by the trapezoid rule; a
    latch inside the tick drives towards the tick's mean command.  The model's tilt is the commanded
    tilt plus J⁻¹·(θ_model − θ_commanded), J the leg Jacobian at home (fixed: the error is
    second order in the tracking error and the tilt), shown ``output_delay_ticks`` late
    (the attitude estimate's own delay).  Parameters in SI; ``frame`` the
    :class:`FramePhaseEstimate` that says when the latch is.
    """

    __slots__ = (
        "frame",
        "dead_band_rad",
        "kp",
        "tau0",
        "inv_w0",
        "inv_inertia",
        "viscous",
        "coulomb",
        "output_delay_ticks",
        "roll",
        "pitch",
        "yaw",
        "home",
        "angles",
        "speeds",
        "latched",
        "_jr",
        "_jp",
        "_ring",
        "_ring_i",
        "_dt",
        "_decay",
        "_inv_damp",
        "trusted",
        "_dt0",
        "_off_s",
    )

    def __init__(
        self,
        geometry: Geometry,
        heave_m: float,
        frame: FramePhaseEstimate,
        no_load_speed_rad_s: float = math.pi / 3.0 / 0.17,
        stall_torque_nm: float = 9.4 * 0.0980665,
        dead_band_rad: float = math.radians(0.45),
        proportional_band_rad: float = math.radians(9.0),
        inertia_kgm2: float = 2.0e-3,
        viscous_nms_rad: float = 0.005,
        coulomb_nm: float = 0.02,
        output_delay_ticks: int = 2,
    ) -> None:
        self.frame = frame
        self.dead_band_rad = dead_band_rad
        self.kp = 1.0 / proportional_band_rad
        tau0 = stall_torque_nm + coulomb_nm
        self.tau0 = tau0
        self.inv_w0 = (stall_torque_nm - viscous_nms_rad * no_load_speed_rad_s) / (
            tau0 * no_load_speed_rad_s
        )
        self.inv_inertia = 1.0 / inertia_kgm2
        # the speed's damping: the motor line's slope and the viscous friction, N·m·s/rad
        self._inv_damp = 1.0 / (tau0 * self.inv_w0 + viscous_nms_rad)
        self._dt = 0.0
        self._decay = 1.0
        self.viscous = viscous_nms_rad
        self.coulomb = coulomb_nm
        self.output_delay_ticks = max(0, int(output_delay_ticks))
        self.home = geometry.home_motor_angle_rad
        ji = inverse_leg_jacobian(geometry, 0.0, 0.0, heave_m)
        if ji is None:
            raise ConfigError(
                "controller.heave_m", heave_m, "a heave whose level pose has a leg Jacobian"
            )
        self._jr = ji[1]
        self._jp = ji[2]
        self.reset()

    def _set_dt(self, dt_s: float) -> None:
        """The speed's decay over one tick of dt_s (s)."""
        self._dt = dt_s
        self._decay = math.exp(-dt_s * self.inv_inertia / self._inv_damp)

    def reset(self, frame_too: bool = True) -> None:
        """At rest at home; ``frame_too``: the frame estimate restarted as well (not after
        the safe pose: the PWM generator ran on)."""
        h = self.home
        self.angles = [h, h, h]
        self.speeds = [0.0, 0.0, 0.0]
        self.latched = [h, h, h]
        self.roll = 0.0
        self.pitch = 0.0
        self.yaw = 0.0
        self._ring = [(0.0, 0.0, 0.0)] * (self.output_delay_ticks + 1)
        self._ring_i = 0
        self.trusted = False
        self._dt0 = 0.0
        # after a restart (the safe pose) the delay + lag model first, as after an overrun
        self._off_s = OFF_PERIOD_HOLD_S
        if frame_too:
            self.frame.reset()

    def follow(
        self,
        commands: tuple[float, ...],
        cmd_roll: float,
        cmd_pitch: float,
        cmd_yaw: float,
        gx: float,
        gy: float,
        have_rate: bool,
        dt_s: float,
    ) -> None:
        """Advance by dt_s (s) under the motor ``commands`` (rad) sent last tick, which
        correspond to the commanded tilt (rad); gx, gy (rad/s) the platform gyro for the
        frame estimate (``have_rate`` False: none this tick)."""
        if not dt_s > 0.0:
            return
        # Off-period ticks (overruns): the output delay is counted in ticks of the period
        # and the frame statistic skips them, so the model is not trusted until
        # OFF_PERIOD_HOLD_S of period ticks have passed (the control step falls back).
        period = self._dt0
        if period == 0.0:
            self._dt0 = period = dt_s
        if abs(dt_s - period) > 0.01 * period:
            self._off_s = OFF_PERIOD_HOLD_S
        elif self._off_s > 0.0:
            self._off_s -= dt_s
        self.trusted = self.frame.locked and self._off_s <= 0.0
        latched = self.latched
        # A latch at share 1 − f of the tick: this tick's single step drives towards the
        # mean command over it, old + f·(new − old) (a fast move would otherwise be a
        # fraction of a tick early or late, up to 0.7° at the servo's top speed).
        f = self.frame.advance(gx, gy, have_rate, dt_s)
        angles = self.angles
        speeds = self.speeds
        db = self.dead_band_rad
        kp = self.kp
        tau0 = self.tau0
        tc = self.coulomb
        if dt_s != self._dt:
            self._set_dt(dt_s)
        decay = self._decay
        inv_damp = self._inv_damp
        c0, c1, c2 = latched
        if f > 0.0:
            n0, n1, n2 = commands
            latched[0] = n0
            latched[1] = n1
            latched[2] = n2
            c0 += f * (n0 - c0)
            c1 += f * (n1 - c1)
            c2 += f * (n2 - c2)
        h = 0.5 * dt_s
        a0, w0 = _servo_tick(c0, angles[0], speeds[0], db, kp, tau0, tc, decay, inv_damp, h)
        a1, w1 = _servo_tick(c1, angles[1], speeds[1], db, kp, tau0, tc, decay, inv_damp, h)
        a2, w2 = _servo_tick(c2, angles[2], speeds[2], db, kp, tau0, tc, decay, inv_damp, h)
        angles[0] = a0
        angles[1] = a1
        angles[2] = a2
        speeds[0] = w0
        speeds[1] = w1
        speeds[2] = w2
        d0 = a0 - commands[0]
        d1 = a1 - commands[1]
        d2 = a2 - commands[2]
        jr = self._jr
        jp = self._jp
        now = (
            cmd_roll + jr[0] * d0 + jr[1] * d1 + jr[2] * d2,
            cmd_pitch + jp[0] * d0 + jp[1] * d1 + jp[2] * d2,
            cmd_yaw,
        )
        # The ring holds the last output_delay_ticks + 1 tilts: now, and the oldest one out.
        ring = self._ring
        i = self._ring_i
        ring[i] = now
        i += 1
        if i == len(ring):
            i = 0
        self._ring_i = i
        out = ring[i]
        self.roll = out[0]
        self.pitch = out[1]
        self.yaw = out[2]
