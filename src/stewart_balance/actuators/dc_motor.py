"""Brushed DC gear motor with a quadrature encoder, driven by a voltage.

The paper's "three PIDs drive three motors" (eq. (23)): the PID's output is the motor
voltage, clamped to the supply.  Model (docs/motors.md), motor shaft quantities with
subscript m, output = motor / N:

    L·di/dt = V − R·i − Ke·ω_m                      (armature circuit)
    τ_out   = η·N·Kt·i                               (gearbox, lumped efficiency η)
    J_out·dω/dt = τ_out + τ_load − b_out·ω − τc_out·sgn ω
    J_out = N²·J_m,  b_out = η·N²·b_m,  τc_out = η·N·τc_m

The current is advanced exactly over each interval for the measured speed held
constant (i(t) relaxes to (V − Ke·N·ω)/R with time constant L/R), so any dt is stable
however short L/R is; the torque returned is that of the interval's mean current.
The encoder counts ``encoder_cpr`` edges per motor revolution (48 for a Pololu 25D:
both edges of both Hall channels); the reading is floor(θ_m·cpr/2π) counts, a step of
2π/(cpr·N) rad at the output.

Per-tick core: plain Python on ``math``.
"""

import math

from stewart_balance.actuators.shaft import Shaft

# Largest internal integration step of ``step()``, s.  The current is exact for any
# step; the shaft's mechanical time constant is ~11 ms, so 1 ms sub-steps keep the
# 2 ms and 0.1 ms results within the tolerance stated in docs/motors.md.

_TWO_PI = 2.0 * math.pi


class DcMotor(Shaft):
    """One DC gear motor with encoder.  SI units; angles and speeds at the output shaft.

    Parameters (floats): ``resistance_ohm`` R (> 0); ``inductance_h`` L (> 0);
    ``kt_nm_a`` Kt (> 0); ``ke_v_s_rad`` Ke (> 0); ``rotor_inertia_kgm2`` J_m (> 0);
    ``viscous_nms_rad`` b_m at the motor shaft (>= 0); ``coulomb_nm`` τc_m at the motor
    shaft (>= 0); ``gear_ratio`` N (> 0, motor turns per output turn); ``efficiency`` η in
    (0, 1]; ``supply_v`` the voltage limit (> 0); ``encoder_cpr`` counts per motor
    revolution (> 0); ``angle_min_rad`` < ``angle_max_rad`` hard end stops of the output.
    """

    command_is_voltage = True

    __slots__ = (
        "coulomb_nm",
        "current_a",
        "efficiency",
        "encoder_angle_rad",
        "encoder_cpr",
        "gear_ratio",
        "inductance_h",
        "ke_v_s_rad",
        "kt_nm_a",
        "resistance_ohm",
        "rotor_inertia_kgm2",
        "supply_v",
        "viscous_nms_rad",
        "_cache_avg",
        "_cache_decay",
        "_cache_dt",
        "_cache_slope",
        "_coulomb_out",
        "_counts_per_rad",
        "_k_emf",
        "_k_tau",
        "_rad_per_count",
        "_viscous_out",
        "_voltage",
    )

    def __init__(
        self,
        resistance_ohm: float = 2.4,
        inductance_h: float = 1.0e-3,
        kt_nm_a: float = 0.01045,
        ke_v_s_rad: float = 0.01045,
        rotor_inertia_kgm2: float = 5.0e-7,
        viscous_nms_rad: float = 1.45e-6,
        coulomb_nm: float = 1.57e-3,
        gear_ratio: float = 34.014,
        efficiency: float = 0.64,
        supply_v: float = 12.0,
        encoder_cpr: float = 48.0,
        angle_min_rad: float = -math.pi,
        angle_max_rad: float = math.pi,
    ) -> None:
        for name, v, positive in (
            ("resistance_ohm", resistance_ohm, True),
            ("inductance_h", inductance_h, True),
            ("kt_nm_a", kt_nm_a, True),
            ("ke_v_s_rad", ke_v_s_rad, True),
            ("rotor_inertia_kgm2", rotor_inertia_kgm2, True),
            ("gear_ratio", gear_ratio, True),
            ("efficiency", efficiency, True),
            ("supply_v", supply_v, True),
            ("encoder_cpr", encoder_cpr, True),
            ("viscous_nms_rad", viscous_nms_rad, False),
            ("coulomb_nm", coulomb_nm, False),
        ):
            if v - v != 0.0 or not (v > 0.0 if positive else v >= 0.0):
                kind = "positive" if positive else "non-negative"
                raise ValueError(f"{name} must be a {kind} finite number, got {v!r}")
        if efficiency > 1.0:
            raise ValueError(f"efficiency must be <= 1, got {efficiency!r}")
        if not angle_min_rad < angle_max_rad:
            raise ValueError("angle_min_rad must be < angle_max_rad")
        self.resistance_ohm = resistance_ohm
        self.inductance_h = inductance_h
        self.kt_nm_a = kt_nm_a
        self.ke_v_s_rad = ke_v_s_rad
        self.rotor_inertia_kgm2 = rotor_inertia_kgm2
        self.viscous_nms_rad = viscous_nms_rad
        self.coulomb_nm = coulomb_nm
        self.gear_ratio = gear_ratio
        self.efficiency = efficiency
        self.supply_v = supply_v
        self.encoder_cpr = encoder_cpr
        n = gear_ratio
        super().__init__(n * n * rotor_inertia_kgm2, angle_min_rad, angle_max_rad)
        self._viscous_out = efficiency * n * n * viscous_nms_rad
        self._coulomb_out = efficiency * n * coulomb_nm
        self._k_tau = efficiency * n * kt_nm_a
        self._k_emf = ke_v_s_rad * n
        self._counts_per_rad = encoder_cpr * n / _TWO_PI
        self._rad_per_count = _TWO_PI / (encoder_cpr * n)
        self._cache_dt = -1.0
        self._cache_decay = 1.0
        self._cache_avg = 1.0
        self._cache_slope = 0.0
        self.current_a = 0.0
        self.encoder_angle_rad = 0.0
        self._voltage = 0.0

    @property
    def output_viscous_nms_rad(self) -> float:
        """Viscous friction seen at the output shaft, η·N²·b_m (N·m·s/rad)."""
        return self._viscous_out

    @property
    def output_coulomb_nm(self) -> float:
        """Coulomb friction seen at the output shaft, η·N·τc_m (N·m)."""
        return self._coulomb_out

    @property
    def encoder_step_rad(self) -> float:
        """One encoder count at the output shaft, 2π/(cpr·N) (rad)."""
        return self._rad_per_count

    def reset(self, angle_rad: float = 0.0) -> None:
        """At rest at ``angle_rad`` with no current and zero voltage held."""
        a = self.rest_at(angle_rad)
        self.current_a = 0.0
        self.encoder_angle_rad = self._rad_per_count * math.floor(a * self._counts_per_rad)
        self._slope = 0.0
        self._voltage = 0.0

    def _coefficients(self, dt_s: float) -> None:
        # Exact first-order relaxation of the current over dt: decay a = exp(−R·dt/L);
        # the mean of i over the interval weights (i0 − i_ss) by f = (1 − a)·L/(R·dt).
        x = self.resistance_ohm * dt_s / self.inductance_h
        a = math.exp(-x)
        f = (1.0 - a) / x if x > 1e-12 else 1.0
        self._cache_dt = dt_s
        self._cache_decay = a
        self._cache_avg = f
        # d(mean torque)/d(speed): the back-EMF damping the current develops within dt
        self._cache_slope = -self._k_tau * self._k_emf / self.resistance_ohm * (1.0 - f)

    def torque_nm(self, command: float, angle_rad: float, speed_rad_s: float, dt_s: float) -> float:
        """Output-shaft motor torque (N·m) over the next ``dt_s`` for voltage ``command``.

        ``command`` (V) is clamped to ±``supply_v`` (``saturated`` then True); a non-finite
        command holds the last one.  ``angle_rad``/``speed_rad_s`` are the measured output
        angle and speed: the speed sets the back-EMF over the interval, the angle the
        encoder reading.  Advances ``current_a`` exactly by ``dt_s``.  Friction is not
        included (``step()``, or a physics engine's joint damping/frictionloss, applies it).
        """
        if not dt_s > 0.0:
            dt_s = 0.0
        if command - command == 0.0:
            self._voltage = command
        v = self._voltage
        vs = self.supply_v
        sat = False
        if v > vs:
            v = vs
            sat = True
        elif v < -vs:
            v = -vs
            sat = True
        if dt_s != self._cache_dt:
            self._coefficients(dt_s)
        i0 = self.current_a
        i_ss = (v - self._k_emf * speed_rad_s) / self.resistance_ohm
        if i_ss - i_ss != 0.0:  # NaN/inf speed from the caller: let the current decay
            i_ss = 0.0
        d = i0 - i_ss
        self.current_a = i_ss + d * self._cache_decay
        tau = self._k_tau * (i_ss + d * self._cache_avg)
        if angle_rad - angle_rad == 0.0:
            self.encoder_angle_rad = self._rad_per_count * math.floor(
                angle_rad * self._counts_per_rad
            )
        self._slope = self._cache_slope
        self.saturated = sat
        self.last_torque_nm = tau
        return tau

    def step(self, command: float, dt_s: float, load_torque_nm: float = 0.0) -> float:
        """Advance motor and output shaft by ``dt_s`` at voltage ``command``; new angle (rad).

        ``load_torque_nm`` is the external torque on the output shaft (N·m, positive in the
        direction of positive angle).  Sub-steps of at most ``MAX_SUBSTEP_S``: each calls
        ``torque_nm`` (exact current), then updates the speed by exponential Euler (exact
        for the speed-linear torque terms), with stiction at rest and hard end stops.
        ``last_torque_nm`` is the mean motor torque over the call.
        """
        if not dt_s > 0.0:
            return self.angle_rad
        th = self.step_shaft(command, dt_s, load_torque_nm, self._viscous_out, self._coulomb_out)
        self.encoder_angle_rad = self._rad_per_count * math.floor(th * self._counts_per_rad)
        return th
