"""The PWM frame phase of the servos, estimated from the platform gyro (per-tick core).

A hobby servo reads its command once per PWM frame (50 Hz) at a phase that the PCA9685's
free-running oscillator keeps to itself; the latch-aware servo model (control/servo_latch.py)
needs to know when that is.  docs/control.md, "The latch-aware servo model", has the method
and its measured lock time, accuracy and pull-in range.  Plain ``math``.
"""

import math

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
