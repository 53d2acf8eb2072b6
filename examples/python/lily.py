"""Reconstruct the real 6-camera cheetah run `lily` (frames 80–179) from Python, then plot a marker's
trajectory and the reprojection error per camera (with matplotlib, if installed).

    pip install .                       # from the repository root; matplotlib optional
    python examples/python/lily.py [LILY_DIR] [OUT_DIR]

LILY_DIR defaults to $ACINONYX_DATA/lily, else ../shared/data/lily.
"""

import os
import pathlib
import sys

import numpy as np

import acinonyx


def main() -> None:
    data = pathlib.Path(os.environ.get("ACINONYX_DATA", "../shared/data"))
    lily = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else data / "lily"
    out = pathlib.Path(sys.argv[2]) if len(sys.argv) > 2 else pathlib.Path("out/lily-python")

    def progress(iteration: int, max_iterations: int, cost: float) -> None:
        print(f"\riteration {iteration}/{max_iterations}, cost {cost:.4e}", end="", file=sys.stderr)

    tty = sys.stderr.isatty()
    rec = acinonyx.reconstruct(lily, start=80, end=179, progress=progress if tty else None)
    if tty:
        print(file=sys.stderr)
    rec.write(out)  # positions.csv, states.csv, uncertainty.csv, summary.json, plots: as the CLI writes them
    s = rec.summary
    print(f"{rec!r}")
    print(f"{s['iterations']} iterations, {s['total_seconds']:.3f} s; wrote {out}")

    marker = "nose" if "nose" in rec.markers else rec.markers[0]
    m = rec.markers.index(marker)
    path = rec.positions[:, m, :]  # frames × 3 (m)
    print(f"{marker}: travelled {np.nansum(np.linalg.norm(np.diff(path, axis=0), axis=1)):.2f} m "
          f"over {len(rec.frames)} frames")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plots (pip install matplotlib)")
        return

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for k, axis in enumerate("xyz"):
        ax1.plot(rec.frames, path[:, k], label=axis)
    ax1.set_xlabel("frame")
    ax1.set_ylabel("position (m)")
    ax1.set_title(f"{marker} trajectory")
    ax1.legend()

    rp = rec.reprojection
    per_camera = [rp["px"][rp["camera"] == c] for c in range(len(rec.cameras))]
    ax2.boxplot(per_camera, showfliers=False)
    ax2.set_xticks(range(1, len(rec.cameras) + 1), rec.cameras)
    ax2.set_ylabel("reprojection error (px)")
    ax2.set_title(f"median {s['reprojection_px']['median']:.2f} px")
    fig.tight_layout()
    png = out / "lily-python.png"
    fig.savefig(png, dpi=120)
    print(f"plots: {png}")


if __name__ == "__main__":
    main()
