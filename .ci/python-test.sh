#!/usr/bin/env bash
# The Python package's checks: `pip install .` into the tests' venv (.ci/venv.sh) and pytest on tests/python.
# The wheel is built by maturin into the repository's target/ (the release artefacts the Rust tests built are
# reused: only the binding crate is compiled anew). The tests compare with the `acinonyx` binary of the same
# sources and, when ../shared/data exists, run on the real data too.
# Usage: bash .ci/python-test.sh [pytest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="$PWD/target"
venv=$(bash .ci/venv.sh | tail -n 1)

echo "== the acinonyx binary the Python results are compared with"
# The test build's binary (.ci/run has just built it: nothing to do then). `cargo build -p acinonyx-cli` would
# resolve features for the CLI alone and rebuild much of the workspace.
cargo test --workspace --release --no-run -q
export ACINONYX_BIN="$CARGO_TARGET_DIR/release/acinonyx"

echo "== pip install . ($venv)"
start=$(date +%s)
"$venv/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps .
echo "installed in $(( $(date +%s) - start )) s"

if [ -d ../shared/data ]; then
  export ACINONYX_DATA="$(cd ../shared/data && pwd)"
else
  echo "../shared/data not found: the real-data tests are skipped"
fi

echo "== pytest tests/python"
# From tests/python, so that `import acinonyx` finds the installed package and not a source folder.
cd tests/python
"$venv/bin/python" -m pytest -q -p no:cacheprovider "$@"
