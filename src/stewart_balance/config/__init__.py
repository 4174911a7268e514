"""Configuration: one TOML file, every setting optional, loaded into frozen objects.

``load_config(path)`` reads a file, ``config_from_mapping(data)`` a parsed table
and ``default_toml()`` prints every setting with its default and allowed range.
Each section lives in its own module; add new sections to ``SECTIONS``.
"""

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path

from stewart_balance.config.base_imu import BaseImuConfig
from stewart_balance.config.controller import ControllerConfig
from stewart_balance.config.fields import build_section, section_toml
from stewart_balance.config.filter import CalibrationConfig, FilterConfig
from stewart_balance.config.geometry import GeometryConfig
from stewart_balance.config.motor import MotorConfig
from stewart_balance.config.plant import PlantConfig, ScenarioConfig
from stewart_balance.config.runtime import RuntimeConfig
from stewart_balance.config.sensor import SensorConfig
from stewart_balance.errors import ConfigError

# (TOML table name, section class, title printed above it)
SECTIONS: tuple[tuple[str, type, str], ...] = (
    ("geometry", GeometryConfig, "Geometry of the 3-RRS mechanism (frames: docs/conventions.md)"),
    ("sensor", SensorConfig, "MPU-6050 settings and its simulation model"),
    ("filter", FilterConfig, "Tilt estimators"),
    ("calibration", CalibrationConfig, "Calibration from a rest recording"),
    ("controller", ControllerConfig, "Control loop: levelling set-point and motor PIDs"),
    ("motor", MotorConfig, "Motor models (servo or DC gear motor)"),
    ("plant", PlantConfig, "Simulated plant"),
    ("scenario", ScenarioConfig, "Simulation scenarios (base motion)"),
    ("runtime", RuntimeConfig, "Hardware runtime: I2C devices, servo mapping, failsafe"),
    ("base_imu", BaseImuConfig, "Optional second IMU on the base (docs/base_imu.md)"),
    (
        "base_imu_calibration",
        CalibrationConfig,
        "Rest calibration of the base IMU, as `calibrate --hardware` reports it",
    ),
)


@dataclasses.dataclass(frozen=True)
class Config:
    """The whole validated configuration."""

    geometry: GeometryConfig = dataclasses.field(default_factory=GeometryConfig)
    sensor: SensorConfig = dataclasses.field(default_factory=SensorConfig)
    filter: FilterConfig = dataclasses.field(default_factory=FilterConfig)
    calibration: CalibrationConfig = dataclasses.field(default_factory=CalibrationConfig)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    motor: MotorConfig = dataclasses.field(default_factory=MotorConfig)
    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    scenario: ScenarioConfig = dataclasses.field(default_factory=ScenarioConfig)
    runtime: RuntimeConfig = dataclasses.field(default_factory=RuntimeConfig)
    base_imu: BaseImuConfig = dataclasses.field(default_factory=BaseImuConfig)
    base_imu_calibration: CalibrationConfig = dataclasses.field(default_factory=CalibrationConfig)


def config_from_mapping(data: Mapping[str, object], source: str | None = None) -> Config:
    """Validate a parsed TOML document; unknown tables and keys are errors."""
    names = {name for name, _, _ in SECTIONS}
    for key, value in data.items():
        if key not in names:
            known = ", ".join(sorted(names))
            raise ConfigError(key, value, f"unknown section; known sections: {known}", source)
    sections: dict[str, object] = {
        name: build_section(cls, data.get(name), name, source) for name, cls, _ in SECTIONS
    }
    return Config(**sections)  # type: ignore[arg-type]


def load_config(path: str | Path | None) -> Config:
    """Load and validate a TOML file; ``None`` gives the defaults."""
    if path is None:
        return Config()
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("--config", str(p), "the file does not exist") from None
    except OSError as exc:
        raise ConfigError("--config", str(p), f"the file cannot be read ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("--config", str(p), f"not valid TOML: {exc}") from None
    return config_from_mapping(data, str(p))


def default_toml() -> str:
    """Commented TOML with every setting at its default; ``load_config`` reads it back."""
    head = (
        "# stewart-balance configuration. Every setting is optional; these are the defaults.\n"
        "# SI units inside the program; degrees appear only where a key says _deg.\n\n"
    )
    return head + "\n".join(section_toml(cls, name, title) for name, cls, title in SECTIONS)
