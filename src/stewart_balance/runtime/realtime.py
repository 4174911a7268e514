"""Real-time set-up of the runtime's process: FIFO priority, a pinned CPU, locked memory.

A 500 Hz loop on a general-purpose Linux (Raspberry Pi OS) misses ticks when the scheduler
lets something else run first, when a page of the process has to come back from swap, or when
a full garbage collection walks every object the start-up left behind.  What helps, each
standard on Linux:

- ``SCHED_FIFO`` at ``[runtime] realtime_priority`` (sched(7)): the loop preempts every
  normal process and runs until it sleeps.  The loop sleeps most of each 2 ms tick, so the
  kernel's real-time throttle (95 % of each second by default) never bites;
- ``sched_setaffinity`` to ``[runtime] realtime_cpu``: the loop stays on one core (with
  ``isolcpus=`` on the kernel command line, a core nothing else uses);
- ``mlockall(MCL_CURRENT | MCL_FUTURE)`` (mlock(2)): no page fault to disk during a tick;
- ``gc.freeze()``: the objects built during start-up move to a permanent generation that the
  collector no longer walks, so a collection during the loop only looks at new garbage.

Each is asked of the operating system in turn.  A refusal (no root or ``CAP_SYS_NICE`` /
``CAP_IPC_LOCK``, not Linux) is recorded and the loop runs on without it: a run at normal
priority is still a valid run, and ``summary.json`` says which parts were applied.  A CPU the
process may not run on is a configuration error.
"""

import ctypes
import gc
import os
from typing import Any

from stewart_balance.errors import ConfigError

MCL_CURRENT = 1  # <sys/mman.h>, the same on every Linux architecture
MCL_FUTURE = 2


def _lock_memory() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        errno = ctypes.get_errno()
        raise OSError(errno, os.strerror(errno))


def _why(exc: BaseException) -> str:
    if isinstance(exc, PermissionError):
        return f"{exc.strerror or exc}: needs root or the capability (run with sudo)"
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return str(exc) or type(exc).__name__


def enter_realtime(priority: int, cpu: int = -1) -> dict[str, Any]:
    """Set this process up for the real-time loop, as far as the operating system allows.

    ``priority``: SCHED_FIFO priority 1..99, 0 = leave the process as it is (nothing else is
    done either); ``cpu``: the CPU to pin the process to, -1 = any.  Returns what was applied:
    ``policy`` ("SCHED_FIFO" or "normal"), ``priority``, ``cpu`` (or None), ``memory_locked``,
    ``gc_frozen`` and ``refused`` (part → reason).  Raises :class:`ConfigError` only for a
    CPU that this process may not use.
    """
    report: dict[str, Any] = {
        "policy": "normal",
        "priority": 0,
        "cpu": None,
        "memory_locked": False,
        "gc_frozen": False,
        "refused": {},
    }
    if priority <= 0:
        return report
    refused: dict[str, str] = report["refused"]
    if cpu >= 0:
        getaffinity = getattr(os, "sched_getaffinity", None)
        if getaffinity is None:
            refused["cpu"] = "CPU affinity is not supported on this operating system"
        else:
            allowed = sorted(getaffinity(0))
            if cpu not in allowed:
                raise ConfigError(
                    "runtime.realtime_cpu",
                    cpu,
                    "must be -1 or a CPU this process may run on: "
                    + ", ".join(str(c) for c in allowed),
                )
            try:
                os.sched_setaffinity(0, {cpu})
                report["cpu"] = cpu
            except OSError as exc:
                refused["cpu"] = _why(exc)
    # Lock after start-up (everything allocated so far) and before the priority, so that a
    # page-in never happens at FIFO priority.
    try:
        _lock_memory()
        report["memory_locked"] = True
    except (OSError, AttributeError) as exc:  # AttributeError: no mlockall in this libc
        refused["memory_locked"] = _why(exc)
    gc.collect()
    gc.freeze()
    report["gc_frozen"] = True
    setscheduler = getattr(os, "sched_setscheduler", None)
    if setscheduler is None:
        refused["priority"] = "SCHED_FIFO is not supported on this operating system"
        return report
    try:
        setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        report["policy"] = "SCHED_FIFO"
        report["priority"] = priority
    except OSError as exc:
        refused["priority"] = _why(exc)
    return report
