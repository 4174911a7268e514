"""The ``[base_imu]`` section: an optional second MPU-6050 fixed to the base (docs/base_imu.md).

Absent by default, so the paper's single-IMU system stays the default; ``simulate
--base-imu`` and ``run --base-imu`` switch it on with the default mounting.
"""

import dataclasses

from stewart_balance.config.fields import setting
from stewart_balance.errors import ConfigError
from stewart_balance.sensors import mpu6050_spec as spec


@dataclasses.dataclass(frozen=True)
class BaseImuConfig:
    enabled: bool = setting(False, "Use a second IMU fixed to the base (feed-forward).")
    mounting_deg: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0),
        "Mounting of the base IMU: ZYX roll, pitch, yaw of its axes in the base frame, degrees.",
        low=-180.0,
        high=180.0,
    )
    i2c_address: int = setting(
        0x69,
        "I2C address of the base IMU (0x69 = AD0 high, so it shares the bus with the platform "
        "IMU at 0x68).",
        low=0x08,
        high=0x77,
    )
    estimator: str = setting(
        "gravity",
        "Tilt estimator of the base IMU.",
        choices=("accel", "gyro", "complementary", "kalman", "gravity"),
    )
    error_source: str = setting(
        "random",
        "Simulation: offsets, scale and cross-axis errors of the base IMU (random = drawn within "
        "the datasheet tolerances from its own seed; configured = the [sensor] values).",
        choices=("ideal", "configured", "random"),
    )
    blend_tau_s: float = setting(
        0.0,
        "Crossover of the base-tilt blend: below 1/(2π·tau) the base tilt comes from the "
        "platform IMU minus the mechanism (feedback), above it from the integrated base gyro "
        "(feed-forward), s; 0 = the base IMU's own tilt estimate alone.",
        low=0.0,
        high=100.0,
    )
    remove_common_acceleration: bool = setting(
        False,
        "Subtract the base's linear acceleration (measured by the base IMU) from the platform "
        "accelerometer before the platform estimator sees it.",
    )
    dlpf_cfg: int = setting(
        3,
        "DLPF_CFG of the base IMU (register 0x1A), its own: a wider bandwidth is less delay "
        "in the feed-forward and more noise (docs/base_imu.md); the sample rate is "
        "[sensor] sample_rate_hz.",
        low=0,
        high=6,
    )
    acc_tau_s: float = setting(
        0.0,
        "Time constant of the filter on the base's angular acceleration (the difference of "
        "its gyro rates), s; 0 = the plain difference (the DLPF already limits its band).",
        low=0.0,
        high=1.0,
    )
    servo_delay_s: float = setting(
        0.0279,
        "Feed-forward: pure delay of the servos' response to a command, s (identified on the "
        "simulated MG996R, scripts/base_imu_table.py --identify).",
        low=0.0,
        high=1.0,
    )
    servo_lag_s: float = setting(
        0.0107,
        "Feed-forward: first-order lag of the servos' response after the delay, s.",
        low=0.0,
        high=1.0,
    )
    dc_delay_s: float = setting(
        0.0066,
        "Feed-forward: pure delay of the DC motors' (with their PIDs) response, s.",
        low=0.0,
        high=1.0,
    )
    dc_lag_s: float = setting(
        0.0053,
        "Feed-forward: first-order lag of the DC motors' response after the delay, s.",
        low=0.0,
        high=1.0,
    )

    def check_sample_rate(self, sample_rate_hz: float, prefix: str = "base_imu") -> None:
        """ConfigError unless the base IMU's DLPF setting can run at ``sample_rate_hz``."""
        try:
            spec.smplrt_div_for(self.dlpf_cfg, sample_rate_hz)
        except ValueError:
            base = spec.gyro_output_rate_hz(self.dlpf_cfg)
            raise ConfigError(
                f"{prefix}.dlpf_cfg",
                self.dlpf_cfg,
                f"at [sensor] sample_rate_hz = {sample_rate_hz:g} Hz: with this DLPF_CFG the "
                f"rate must be {base:g} Hz / n for an integer n = 1..256",
            ) from None

    def response(self, dc: bool) -> tuple[float, float]:
        """(delay s, lag s) of the motors' response the feed-forward inverts."""
        if dc:
            return self.dc_delay_s, self.dc_lag_s
        return self.servo_delay_s, self.servo_lag_s

    def sensing_delay_s(self) -> float:
        """Group delay of the base IMU's gyro through its DLPF, s (datasheet [RM 4.3])."""
        return spec.DLPF_TABLE[self.dlpf_cfg][3] * 1e-3


def feed_forward_prediction(delay_s: float, lag_s: float, sensing_s: float) -> tuple[float, float]:
    """(T s, K s²) of the prediction b + T·ḃ + K·b̈ for a response e^(−sD)/(1 + τs).

    Commanding −b(t + T) through the delay D and lag τ after a measurement delayed by S
    leaves an error that vanishes to second order in s when 1 + Ts + Ks² matches
    (1 + τs)·e^(s(D + S)) to second order: T = D + S + τ, K = (D + S)·τ + (D + S)²/2.
    """
    d = delay_s + sensing_s
    return d + lag_s, d * lag_s + 0.5 * d * d
