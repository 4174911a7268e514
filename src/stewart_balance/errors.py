"""The package's exceptions.

Every error derives from :class:`StewartError` and also from the built-in
exception that matches it, so callers can catch either.  This module is part of
the per-tick core: plain Python, no imports.
"""


class StewartError(Exception):
    """Base class of every error raised on purpose by stewart-balance."""


try:

    class _ValueError(StewartError, ValueError):
        """Base of the errors that are also ValueErrors (catchable as either in CPython)."""

except TypeError:  # MicroPython allows one built-in exception base per class
    _ValueError = StewartError  # type: ignore[misc, assignment]


class ConfigError(_ValueError):
    """An invalid configuration value.

    ``key`` is the dotted TOML key (``geometry.rod_length_m``), ``value`` the
    offending value and ``allowed`` a human-readable statement of what is allowed.
    """

    def __init__(self, key: str, value: object, allowed: str, source: str | None = None) -> None:
        self.key = key
        self.value = value
        self.allowed = allowed
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{key} = {value!r} is invalid: {allowed}")


class UnreachablePoseError(_ValueError):
    """A pose (or a set of motor angles) the mechanism cannot take.

    ``leg`` is the leg index 0..2, ``constraint`` names the violated constraint
    (``"rod cannot reach"``, ``"motor limit"``, ...) and ``excess`` says by how much,
    in ``excess_unit`` (m or rad).
    """

    def __init__(
        self, leg: int, constraint: str, excess: float, excess_unit: str, detail: str
    ) -> None:
        self.leg = leg
        self.constraint = constraint
        self.excess = excess
        self.excess_unit = excess_unit
        super().__init__(f"leg {leg}: {constraint}: {detail}")


class NonFiniteInputError(_ValueError):
    """A NaN or infinity where a finite number is required."""


class AssemblyError(_ValueError):
    """Forward kinematics found no assembly for the given motor angles."""


class InputDataError(_ValueError):
    """A malformed input file; the message names the file, line and column."""


try:

    class PhysicsDivergedError(StewartError, ArithmeticError):
        """The MuJoCo plant reported an unstable or non-finite state (it would silently
        reset it); sim/mujoco_plant.py raises it instead."""

except TypeError:  # MicroPython: one built-in exception base per class (see _ValueError)
    PhysicsDivergedError = StewartError  # type: ignore[misc, assignment]
