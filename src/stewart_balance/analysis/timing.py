"""Benchmark timing with a stated method: warm-up, repeats, medians, gc state.

Used by ``stewart-balance bench``.  Figures are medians of repeated batches so a
shared, noisy machine disturbs them less; timing never appears in unit tests.
"""

import gc
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any


def per_call_us(
    fn: Callable[..., Any],
    args: Sequence[tuple[Any, ...]],
    *,
    repeats: int = 7,
    min_batch_s: float = 0.05,
    disable_gc: bool = True,
) -> dict[str, float]:
    """Median and spread of the time per call (µs) of ``fn`` cycling over ``args``.

    Each repeat runs whole passes over ``args`` until at least ``min_batch_s`` has
    elapsed; one warm-up pass precedes the repeats.  The garbage collector is off during
    the batches when ``disable_gc`` (the per-tick core allocates no cycles).
    """
    for a in args:  # warm-up
        fn(*a)
    was_enabled = gc.isenabled()
    if disable_gc:
        gc.disable()
    samples = []
    try:
        for _ in range(repeats):
            calls = 0
            t0 = time.perf_counter()
            while True:
                for a in args:
                    fn(*a)
                calls += len(args)
                elapsed = time.perf_counter() - t0
                if elapsed >= min_batch_s:
                    break
            samples.append(elapsed / calls * 1e6)
    finally:
        if was_enabled:
            gc.enable()
    return {
        "median_us": statistics.median(samples),
        "min_us": min(samples),
        "max_us": max(samples),
        "repeats": float(repeats),
    }


def each_call_us(
    fn: Callable[..., Any],
    args: Sequence[tuple[Any, ...]],
    *,
    calls: int = 100_000,
    reset: Callable[[], Any] | None = None,
) -> dict[str, float]:
    """Per-call latency distribution (µs): median, p99 and max over ``calls`` timed calls.

    Every call is timed on its own with ``perf_counter_ns`` (its overhead, see
    :func:`timer_overhead_us`, is included), the way a real-time loop sees one tick.
    GC stays on.  ``reset`` (untimed) runs before the warm-up pass and before every
    pass over ``args``: a stateful step replays a recorded closed-loop run from its
    start each time instead of running open loop from where the last pass ended.
    """
    n = len(args)
    if reset is not None:
        reset()
    for a in args:
        fn(*a)
    t = time.perf_counter_ns
    lat = [0] * calls
    for k in range(calls):
        if k % n == 0 and reset is not None:
            reset()
        a = args[k % n]
        t0 = t()
        fn(*a)
        lat[k] = t() - t0
    lat.sort()
    return {
        "median_us": lat[calls // 2] / 1e3,
        "p99_us": lat[int(calls * 0.99)] / 1e3,
        "max_us": lat[-1] / 1e3,
        "calls": float(calls),
    }


def batch_s(
    fn: Callable[[], Any], *, repeats: int = 5, disable_gc: bool = True
) -> dict[str, float]:
    """Median and spread of the wall time (s) of one call of ``fn()`` (a whole batch).

    One warm-up call precedes the ``repeats`` timed calls (it also triggers any
    compilation); the garbage collector is off during the timed calls when
    ``disable_gc``.
    """
    fn()
    was_enabled = gc.isenabled()
    if disable_gc:
        gc.disable()
    samples = []
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - t0)
    finally:
        if was_enabled:
            gc.enable()
    return {
        "median_s": statistics.median(samples),
        "min_s": min(samples),
        "max_s": max(samples),
        "repeats": float(repeats),
    }


def timer_overhead_us(calls: int = 100_000) -> float:
    """Median cost (µs) of one ``perf_counter_ns`` pair around nothing: the floor that
    :func:`each_call_us` and :func:`long_run` include in every figure."""
    t = time.perf_counter_ns
    lat = [0] * calls
    for k in range(calls):
        t0 = t()
        lat[k] = t() - t0
    lat.sort()
    return lat[calls // 2] / 1e3


def long_run(
    fn: Callable[..., Any],
    args: Sequence[tuple[Any, ...]],
    *,
    ticks: int = 1_000_000,
    threshold_us: float = 2000.0,
    reset: Callable[[], Any] | None = None,
    rest_after_s: float = 0.0,
    rest_s: float = 0.0,
) -> dict[str, float]:
    """Time every one of ``ticks`` calls (cycling over ``args``), as a real-time loop does.

    Returns the max and the count of calls slower than ``threshold_us``, plus the
    median and p99 (from a 1 µs-bin histogram, so memory stays flat for 10⁶ ticks).
    GC stays on: a long-running loop lives with it.  ``reset`` as in :func:`each_call_us`.
    """
    n = len(args)
    if reset is not None:
        reset()
    for a in args:
        fn(*a)
    t = time.perf_counter_ns
    thr = int(threshold_us * 1e3)
    bins = [0] * 10_001  # µs bins; the last one holds everything ≥ 10 ms
    worst = 0
    over = 0
    busy = 0
    rest_after = int(rest_after_s * 1e9) if rest_s > 0 else 1 << 62
    for k in range(ticks):
        if k % n == 0 and reset is not None:
            reset()
        a = args[k % n]
        if busy > rest_after:
            time.sleep(rest_s)
            busy = 0
        t0 = t()
        fn(*a)
        dt = t() - t0
        busy += dt
        if dt > worst:
            worst = dt
        if dt > thr:
            over += 1
        b = dt // 1000
        bins[b if b < 10_000 else 10_000] += 1

    def quantile(q: float) -> float:
        target = q * ticks
        acc = 0
        for b, c in enumerate(bins):
            acc += c
            if acc >= target:
                return b + 0.5
        return float(len(bins))

    return {
        "ticks": float(ticks),
        "max_tick_us": worst / 1e3,
        "ticks_over_threshold": float(over),
        "threshold_us": threshold_us,
        "median_us_1us_bins": quantile(0.5),
        "p99_us_1us_bins": quantile(0.99),
    }
