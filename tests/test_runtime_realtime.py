"""The runtime's real-time set-up (runtime/realtime.py): what it asks of the OS, and that a
refusal is reported instead of raised.

The calls that change the scheduling of a process run in a child process, so that the test
session itself never runs at FIFO priority or pinned to one CPU.
"""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from stewart_balance.cli.main import main
from stewart_balance.config import Config
from stewart_balance.errors import ConfigError
from stewart_balance.runtime import realtime
from stewart_balance.runtime.realtime import enter_realtime
from stewart_balance.runtime.session import dry_run_world, run_session


def test_priority_zero_changes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []
    monkeypatch.setattr(realtime, "_lock_memory", lambda: calls.append("mlockall"))
    monkeypatch.setattr(realtime.gc, "freeze", lambda: calls.append("freeze"))
    report = enter_realtime(0, 1)
    assert calls == []
    assert report["policy"] == "normal" and report["priority"] == 0
    assert report["cpu"] is None and report["refused"] == {}


def test_refusals_are_reported_not_raised(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_args: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(realtime, "_lock_memory", refuse)
    monkeypatch.setattr(realtime.os, "sched_setscheduler", refuse)
    monkeypatch.setattr(realtime.os, "sched_setaffinity", refuse)
    monkeypatch.setattr(realtime.gc, "freeze", lambda: None)
    cpu = min(os.sched_getaffinity(0))
    report = enter_realtime(50, cpu)
    assert report["policy"] == "normal" and report["priority"] == 0
    assert report["cpu"] is None and report["memory_locked"] is False
    assert set(report["refused"]) == {"priority", "cpu", "memory_locked"}
    assert all("sudo" in why for why in report["refused"].values())


def test_cpu_outside_the_affinity_is_a_config_error() -> None:
    cpu = max(os.sched_getaffinity(0)) + 1
    with pytest.raises(ConfigError, match=r"runtime\.realtime_cpu"):
        enter_realtime(50, cpu)


# In a child: the report, and what the OS says afterwards about the child's own scheduling.
_CHILD = """
import json, os, sys
from stewart_balance.runtime.realtime import enter_realtime
report = enter_realtime(int(sys.argv[1]), int(sys.argv[2]))
report["os_policy_fifo"] = os.sched_getscheduler(0) == os.SCHED_FIFO
report["os_priority"] = os.sched_getparam(0).sched_priority
report["os_cpus"] = sorted(os.sched_getaffinity(0))
print(json.dumps(report))
"""


def test_the_report_says_what_the_os_applied() -> None:
    """Either way (allowed or refused on this machine), the report matches the OS's view."""
    cpu = min(os.sched_getaffinity(0))
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, "10", str(cpu)],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    report = json.loads(out.stdout)
    if "priority" in report["refused"]:
        assert report["policy"] == "normal" and not report["os_policy_fifo"]
    else:
        assert report["policy"] == "SCHED_FIFO" and report["os_policy_fifo"]
        assert report["priority"] == report["os_priority"] == 10
    if "cpu" not in report["refused"]:
        assert report["cpu"] == cpu and report["os_cpus"] == [cpu]
    assert report["gc_frozen"] is True


def test_run_with_a_cpu_it_may_not_use_is_a_clean_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cpu = max(os.sched_getaffinity(0)) + 1
    cfg = tmp_path / "rt.toml"
    cfg.write_text(f"[runtime]\nrealtime_priority = 10\nrealtime_cpu = {cpu}\n")
    argv = ["run", "--dry-run", "--duration-s", "0.2", "--config", str(cfg)]
    assert main([*argv, "--output", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "runtime.realtime_cpu" in err and "Traceback" not in err


def test_a_refused_cpu_leaves_every_servo_output_off(tmp_path: Path) -> None:
    """The CPU check comes after the servos started: the run must switch them off again."""
    cpu = max(os.sched_getaffinity(0)) + 1
    cfg = Config()
    cfg = dataclasses.replace(
        cfg, runtime=dataclasses.replace(cfg.runtime, realtime_priority=10, realtime_cpu=cpu)
    )
    world, clock = dry_run_world(cfg, "level-hold", 0.2, 1)
    with pytest.raises(ConfigError, match=r"runtime\.realtime_cpu"):
        run_session(cfg, tmp_path, True, 0.2, world=world, clock=clock, handle_signals=False)
    assert [world.pca.pulse_s(ch) for ch in cfg.runtime.servo_channels] == [None, None, None]
