"""MG996R-class hobby servo: PWM-frame latch, dead band, P loop on a torque–speed line.

The servo is a brushed DC motor behind a spur gear train with its own position loop
(docs/motors.md).  Our controller only chooses the pulse width, i.e. the angle command;
the servo's electronics do the rest:

- the command is read once per PWM frame (50 Hz: every 20 ms, at a phase relative to our
  control loop fixed by ``frame_phase_s``), so a new command waits 0–20 ms;
- commands are clamped to the travel and optionally quantised (pulse resolution);
- inside the dead band (±``dead_band_rad`` of position error) the motor is off; outside it
  the drive is proportional, ``duty = e / proportional_band_rad`` clamped to ±1;
- the motor torque at the output follows the linear torque–speed line
  ``τ = τ0·(duty − ω/ω0)``, clamped to ±τ0 (the motor's own stall torque; the driver
  never passes more than stall current);
- the output shaft carries the reflected rotor inertia J, viscous friction b and Coulomb
  gear friction τc.  τ0 and ω0 are chosen so that, after b and τc, the *output* follows
  the datasheet line exactly: τ_net = τ_stall·(1 − ω/ω_max) at full drive, i.e. the
  no-load speed is ω_max and a load of τ_stall stops it.

A load between τ_stall and τ_stall + 2·τc holds the servo still (static gear friction);
a larger one back-drives it.

Per-tick core: plain Python on ``math``.
"""

import math

from stewart_balance.actuators.shaft import Shaft

# Largest internal integration step of ``step()``, s.  The P loop's small-signal natural
# frequency is ~55 rad/s, so 1 ms keeps ω_n·h < 0.06; docs/motors.md shows the step
# response figures agree with 0.05 ms steps.


class ServoMotor(Shaft):
    """One hobby servo.  SI units; angles are the servo's output angle, 0 = pulse centre.

    Parameters (floats):
    ``no_load_speed_rad_s`` ω_max (> 0, 60°/0.17 s = 6.16 rad/s for the MG996R at 4.8 V);
    ``stall_torque_nm`` τ_stall (> 0, 9.4 kgf·cm = 0.922 N·m);
    ``frame_period_s`` PWM frame period (> 0, 0.020 s at 50 Hz);
    ``frame_phase_s`` time from ``reset()`` to the first frame boundary, in [0, period);
    ``dead_band_rad`` half-width of the error dead band (>= 0);
    ``proportional_band_rad`` error at which the drive saturates (> 0);
    ``angle_min_rad``, ``angle_max_rad`` travel limits (min < max);
    ``inertia_kgm2`` output-side inertia (reflected rotor + gears, > 0);
    ``viscous_nms_rad`` output-side viscous friction b (>= 0, b·ω_max < τ_stall);
    ``coulomb_nm`` output-side Coulomb (gear) friction τc (>= 0);
    ``command_resolution_rad`` command quantum (pulse resolution), 0 = continuous.
    """

    command_is_voltage = False

    __slots__ = (
        "command_resolution_rad",
        "coulomb_nm",
        "dead_band_rad",
        "frame_period_s",
        "frame_phase_s",
        "latched_command_rad",
        "no_load_speed_rad_s",
        "proportional_band_rad",
        "stall_torque_nm",
        "viscous_nms_rad",
        "_kp",
        "_tau0",
        "_inv_w0",
        "_to_frame_s",
    )

    def __init__(
        self,
        no_load_speed_rad_s: float = math.pi / 3.0 / 0.17,
        stall_torque_nm: float = 9.4 * 0.0980665,
        frame_period_s: float = 0.020,
        frame_phase_s: float = 0.0,
        dead_band_rad: float = math.radians(0.45),
        proportional_band_rad: float = math.radians(9.0),
        angle_min_rad: float = -0.5 * math.pi,
        angle_max_rad: float = 0.5 * math.pi,
        inertia_kgm2: float = 2.0e-3,
        viscous_nms_rad: float = 0.005,
        coulomb_nm: float = 0.02,
        command_resolution_rad: float = 0.0,
    ) -> None:
        for name, v, positive in (
            ("no_load_speed_rad_s", no_load_speed_rad_s, True),
            ("stall_torque_nm", stall_torque_nm, True),
            ("frame_period_s", frame_period_s, True),
            ("proportional_band_rad", proportional_band_rad, True),
            ("inertia_kgm2", inertia_kgm2, True),
            ("frame_phase_s", frame_phase_s, False),
            ("dead_band_rad", dead_band_rad, False),
            ("viscous_nms_rad", viscous_nms_rad, False),
            ("coulomb_nm", coulomb_nm, False),
            ("command_resolution_rad", command_resolution_rad, False),
        ):
            if v - v != 0.0 or not (v > 0.0 if positive else v >= 0.0):
                kind = "positive" if positive else "non-negative"
                raise ValueError(f"{name} must be a {kind} finite number, got {v!r}")
        if not frame_phase_s < frame_period_s:
            raise ValueError(f"frame_phase_s must be < frame_period_s, got {frame_phase_s!r}")
        if not angle_min_rad < angle_max_rad:
            raise ValueError("angle_min_rad must be < angle_max_rad")
        if not viscous_nms_rad * no_load_speed_rad_s < stall_torque_nm:
            raise ValueError("viscous friction alone would stop the servo below its no-load speed")
        self.no_load_speed_rad_s = no_load_speed_rad_s
        self.stall_torque_nm = stall_torque_nm
        self.frame_period_s = frame_period_s
        self.frame_phase_s = frame_phase_s
        self.dead_band_rad = dead_band_rad
        self.proportional_band_rad = proportional_band_rad
        super().__init__(inertia_kgm2, angle_min_rad, angle_max_rad)
        self.viscous_nms_rad = viscous_nms_rad
        self.coulomb_nm = coulomb_nm
        self.command_resolution_rad = command_resolution_rad
        # Motor line before friction: τ0 = τ_stall + τc so the output stalls at τ_stall;
        # ω0 from τ0·(1 − ω_max/ω0) = τc + b·ω_max, so the output's no-load speed is ω_max.
        tau0 = stall_torque_nm + coulomb_nm
        self._tau0 = tau0
        self._inv_w0 = (stall_torque_nm - viscous_nms_rad * no_load_speed_rad_s) / (
            tau0 * no_load_speed_rad_s
        )
        self._kp = 1.0 / proportional_band_rad
        self.latched_command_rad = 0.0
        self._slope = -tau0 * self._inv_w0
        self._to_frame_s = frame_phase_s

    @property
    def output_viscous_nms_rad(self) -> float:
        """Viscous friction at the output shaft, b (N·m·s/rad); same name as ``DcMotor``."""
        return self.viscous_nms_rad

    @property
    def output_coulomb_nm(self) -> float:
        """Coulomb friction at the output shaft, τc (N·m); same name as ``DcMotor``."""
        return self.coulomb_nm

    def reset(self, angle_rad: float = 0.0) -> None:
        """At rest at ``angle_rad`` (clamped to the travel), holding that angle as command."""
        self.latched_command_rad = self.rest_at(angle_rad)
        self._slope = -self._tau0 * self._inv_w0
        self._to_frame_s = self.frame_phase_s

    def torque_nm(self, command: float, angle_rad: float, speed_rad_s: float, dt_s: float) -> float:
        """Motor torque at the output shaft (N·m) over the next ``dt_s`` seconds.

        ``command`` is the angle command (rad) our controller is sending now; it is latched
        only if a PWM frame boundary falls within [now, now + dt_s); a non-finite command
        keeps the last one.  ``angle_rad`` and ``speed_rad_s`` are the measured output angle
        (the servo's potentiometer) and speed.  Friction is not included (``step()``, or a
        physics engine's joint damping/frictionloss, applies it).  Never NaN; |τ| <= τ0.
        """
        if not dt_s > 0.0:
            dt_s = 0.0
        tf = self._to_frame_s
        if tf < dt_s or tf == 0.0:
            if command - command == 0.0:
                c = command
                if c > self.angle_max_rad:
                    c = self.angle_max_rad
                elif c < self.angle_min_rad:
                    c = self.angle_min_rad
                q = self.command_resolution_rad
                if q > 0.0:
                    c = q * math.floor(c / q + 0.5)
                    if c > self.angle_max_rad:
                        c -= q
                    elif c < self.angle_min_rad:
                        c += q
                self.latched_command_rad = c
            period = self.frame_period_s
            tf += period * (1 + int((dt_s - tf) / period)) if tf < dt_s else period
        self._to_frame_s = tf - dt_s
        e = self.latched_command_rad - angle_rad
        db = self.dead_band_rad
        duty = self._kp * e if (e > db or e < -db) else 0.0
        sat = False
        if duty > 1.0:
            duty = 1.0
            sat = True
        elif duty < -1.0:
            duty = -1.0
            sat = True
        tau0 = self._tau0
        tau = tau0 * (duty - speed_rad_s * self._inv_w0)
        slope = -tau0 * self._inv_w0
        if tau > tau0:
            tau = tau0
            slope = 0.0
            sat = True
        elif tau < -tau0:
            tau = -tau0
            slope = 0.0
            sat = True
        elif tau - tau != 0.0:  # NaN angle or speed from the caller: no drive
            tau = 0.0
            slope = 0.0
        self._slope = slope
        self.saturated = sat
        self.last_torque_nm = tau
        return tau

    def step(self, command: float, dt_s: float, load_torque_nm: float = 0.0) -> float:
        """Advance the servo and its output shaft by ``dt_s``; returns the new angle (rad).

        ``load_torque_nm`` is the external torque on the output shaft (N·m, positive in the
        direction of positive angle).  Integrates J·dω/dt = τ_motor + τ_load − b·ω − τc·sgn ω
        with sub-steps of at most ``MAX_SUBSTEP_S``, an exponential (exact for the
        speed-linear part) speed update, stiction when at rest, and hard end stops at the
        travel limits.  ``last_torque_nm`` is the mean motor torque over the call.
        """
        return self.step_shaft(command, dt_s, load_torque_nm, self.viscous_nms_rad, self.coulomb_nm)
