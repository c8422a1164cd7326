"""``exsce-gen plot``: joint positions, velocities and torques of a sim-target log (CSV)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from exsce.errors import UsageError
from exsce.output import write_file


def read_log(path: Path | str) -> tuple[list[str], list[list[float]]]:
    """The header and the rows of a sim log (every value a float)."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise UsageError(f"{path}: {exc.strerror or exc}") from None
    if not rows or not rows[0] or rows[0][0] != "t":
        raise UsageError(f"{path}: not a sim log (the header must start with 't')")
    header = rows[0]
    data = []
    for k, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise UsageError(f"{path}:{k}: {len(row)} values, the header has {len(header)}")
        try:
            data.append([float(v) for v in row])
        except ValueError:
            raise UsageError(f"{path}:{k}: not a number") from None
    if not data:
        raise UsageError(f"{path}: no samples")
    return header, data


def plot_log(path: Path | str, output: Path | str) -> int:
    """Draw q, qd and tau of every joint against time into ``output``; returns the sample count."""
    header, data = read_log(path)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise UsageError('plot needs matplotlib: pip install "exsce[plot]" (or pip install matplotlib)') from None
    t = [r[0] for r in data]
    groups = [("q_", "position (rad or m)"), ("qd_", "velocity (rad/s or m/s)"), ("tau_", "torque (N·m or N)")]
    fig, axes = plt.subplots(len(groups), 1, sharex=True, figsize=(9, 8))
    for ax, (pfx, label) in zip(axes, groups, strict=True):
        for i, name in enumerate(header):
            if name.startswith(pfx) and not (pfx == "q_" and name.startswith("qd_")):
                ax.plot(t, [r[i] for r in data], label=name[len(pfx) :], linewidth=1)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small", ncol=4)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(Path(path).name)
    fig.tight_layout()
    output = Path(output)
    fmt = output.suffix[1:].lower() or "png"
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        plt.close(fig)
        raise UsageError(f"{output}: unknown image type '.{fmt}' (use one of {', '.join(sorted(supported))})")
    image = io.BytesIO()
    fig.savefig(image, format=fmt, dpi=100)
    plt.close(fig)
    write_file(output, image.getvalue())
    return len(data)
