"""Figure of the servo identification: measured against fitted crank response per step size.

Only this module (with the other plot modules) imports matplotlib (Agg backend).
"""

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

WINDOW_S = 0.3  # shown after each up-step's write


def plot_identification(datas: Sequence[Any], path: Path) -> Path:
    """One panel per step size: each crank's measured (gyro-integrated) offset from its
    pre-step angle, degrees, against time from the write, ms, solid, and the fitted
    latch model's, dashed.  ``datas``: analysis.servo_identify.CrankData with ``fitted``."""
    sizes = sorted({m.size_rad for cd in datas for m in cd.moves})
    n = len(sizes)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    colours = ("tab:blue", "tab:orange", "tab:green")
    for k, size in enumerate(sizes):
        ax = axes[k // cols][k % cols]
        for cd in datas:
            for m, tw in zip(cd.moves, cd.move_t, strict=True):
                if m.size_rad != size or m.offset_rad == 0.0:
                    continue
                sel = (cd.t >= tw - 0.01) & (cd.t < tw + WINDOW_S)
                t_ms = (cd.t[sel] - tw) * 1e3
                ref = cd.angle[sel][0]
                c = colours[cd.crank % 3]
                ax.plot(t_ms, np.degrees(cd.angle[sel] - ref), color=c, lw=1.2)
                ax.plot(
                    t_ms,
                    np.degrees(cd.fitted[sel] - cd.fitted[sel][0]),
                    color=c,
                    lw=1.0,
                    ls="--",
                )
        ax.axhline(math.degrees(size), color="0.6", lw=0.6, ls=":")
        ax.set_title(f"{math.degrees(size):g}° step", fontsize=9)
        ax.set_xlabel("ms after the write", fontsize=8)
        ax.set_ylabel("crank, °", fontsize=8)
        ax.tick_params(labelsize=7)
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].axis("off")
    handles = [
        matplotlib.lines.Line2D([], [], color=colours[cd.crank % 3], label=f"crank {cd.crank}")
        for cd in datas
    ]
    handles += [
        matplotlib.lines.Line2D([], [], color="k", lw=1.2, label="measured (gyro)"),
        matplotlib.lines.Line2D([], [], color="k", lw=1.0, ls="--", label="fitted model"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8)
    fig.suptitle("Servo identification: crank response per step size", fontsize=10)
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
