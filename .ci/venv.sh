#!/usr/bin/env bash
# Makes (once) the Python virtual environment the tests use: numpy and h5py as independent readers and writers
# of the formats acinonyx exchanges, pytest and maturin for the Python package, pandas for
# Reconstruction.to_pandas. Prints the venv's path on the last line of stdout; exits non-zero with a
# reason when a package cannot be installed.
# Usage: venv=$(bash .ci/venv.sh | tail -n 1)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${ACINONYX_VENV:-$PWD/target/ci-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv" >&2
fi
if ! "$venv/bin/python" -c 'import numpy, h5py, pytest, maturin, pandas' 2>/dev/null; then
  "$venv/bin/pip" install --quiet --disable-pip-version-check numpy h5py pytest pandas 'maturin>=1.5,<2' >&2
fi
echo "$venv"
