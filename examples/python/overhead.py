"""The Python package's overhead against the command line: lily frames 80–179 reconstructed and written
through `acinonyx.reconstruct(...).write(...)` and through `acinonyx reconstruct`, alternating, several
times; prints each run's wall time and the medians.

    python examples/python/overhead.py [--repeats N] [--bin target/release/acinonyx] [LILY_DIR]
"""

import argparse
import os
import pathlib
import statistics
import subprocess
import tempfile
import time

import acinonyx


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("lily", nargs="?", default=pathlib.Path(os.environ.get("ACINONYX_DATA", "../shared/data")) / "lily")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--bin", default="target/release/acinonyx")
    a = ap.parse_args()
    cli_s, py_s = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.repeats):
            t = time.perf_counter()
            subprocess.run([a.bin, "reconstruct", str(a.lily), "--start", "80", "--end", "179",
                            "--out", f"{tmp}/cli"], check=True, capture_output=True)
            cli_s.append(time.perf_counter() - t)
            t = time.perf_counter()
            acinonyx.reconstruct(a.lily, start=80, end=179).write(f"{tmp}/py")
            py_s.append(time.perf_counter() - t)
            print(f"run {k + 1}: CLI {cli_s[-1]:.3f} s, Python {py_s[-1]:.3f} s")
    c, p = statistics.median(cli_s), statistics.median(py_s)
    print(f"median of {a.repeats}: CLI {c:.3f} s, Python {p:.3f} s ({100 * (p / c - 1):+.1f} %)")


if __name__ == "__main__":
    main()
