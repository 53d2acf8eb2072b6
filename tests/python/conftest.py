"""Fixtures of the Python package's tests: the `acinonyx` binary they compare with, the demo trial it
writes, and the real data (`ACINONYX_DATA`, skipped with a message when absent)."""

import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]

# summary.json's keys that measure the run (wall-clock times), not its result.
TIMING_KEYS = {"solver_timing"}


def without_timings(value):
    """summary.json without wall-clock times (keys ending in `_seconds`, `solver_timing`)."""
    if isinstance(value, dict):
        return {
            k: without_timings(v)
            for k, v in value.items()
            if not k.endswith("_seconds") and k not in TIMING_KEYS
        }
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


REPORT_DATA_TAG = b'<script id="data" type="application/json">'


def report_parts(page):
    """report.html as (the page around its embedded data, the data without wall-clock times)."""
    start = page.index(REPORT_DATA_TAG) + len(REPORT_DATA_TAG)
    end = page.index(b"</script>", start)
    return page[:start] + page[end:], without_timings(json.loads(page[start:end]))


def folder_files(path):
    return sorted(p.name for p in pathlib.Path(path).iterdir())


def assert_same_outputs(cli_dir, py_dir):
    """The two output folders hold the same files, byte for byte, except summary.json's times."""
    assert folder_files(cli_dir) == folder_files(py_dir)
    for name in folder_files(cli_dir):
        a = (pathlib.Path(cli_dir) / name).read_bytes()
        b = (pathlib.Path(py_dir) / name).read_bytes()
        if name == "summary.json":
            assert without_timings(json.loads(a)) == without_timings(json.loads(b))
        elif name == "report.html":
            # The page embeds the summary: its data is compared without the times, the rest byte for byte.
            assert report_parts(a) == report_parts(b), "report.html differs between the CLI and Python"
        else:
            assert a == b, f"{name} differs between the CLI and Python"


@pytest.fixture(scope="session")
def acinonyx_bin():
    """The command-line tool built from the same sources (ACINONYX_BIN, else target/release/acinonyx)."""
    path = pathlib.Path(os.environ.get("ACINONYX_BIN", REPO / "target" / "release" / "acinonyx"))
    if not path.is_file():
        pytest.fail(f"{path}: no acinonyx binary (cargo build --release -p acinonyx-cli, or set ACINONYX_BIN)")
    return path


@pytest.fixture(scope="session")
def run_cli(acinonyx_bin):
    def run(*args, check=True):
        p = subprocess.run([str(acinonyx_bin), *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"acinonyx {' '.join(map(str, args))} failed:\n{p.stderr}")
        return p

    return run


@pytest.fixture(scope="session")
def demo(tmp_path_factory, run_cli):
    """`acinonyx demo`'s folder: the synthetic trial (trial/) and the CLI's reconstructions (fte/, tri/)."""
    out = tmp_path_factory.mktemp("demo")
    run_cli("demo", "--out", out, "--frames", 60, "--cameras", 4)
    return out


@pytest.fixture(scope="session")
def data_dir():
    """The real data (ACINONYX_DATA), or a skip saying how to run these tests."""
    d = os.environ.get("ACINONYX_DATA")
    if not d or not pathlib.Path(d).is_dir():
        pytest.skip("real data not found: set ACINONYX_DATA to the shared data folder (e.g. ../shared/data)")
    return pathlib.Path(d)
