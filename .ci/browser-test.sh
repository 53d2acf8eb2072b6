#!/usr/bin/env bash
# The report page in a real browser: renders a report in headless Chromium at given frames and views and
# checks the screenshot (not blank, the skeleton's markers where their known 3-D positions project) and
# that the page logged no error (crates/acinonyx-report/tests/browser.rs). Chromium comes from the
# distribution (`apt-get install -y chromium`); where it is missing this says so and skips the test: it
# is never counted as passed.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${ACINONYX_CHROMIUM:-}"
if [ -z "$bin" ]; then
  for c in /usr/bin/chromium /usr/bin/chromium-browser; do
    if [ -x "$c" ]; then bin="$c"; break; fi
  done
fi
if [ -z "$bin" ]; then
  echo "skipped: headless browser test: no Chromium (apt-get install -y chromium)"
  exit 0
fi
echo "browser: $("$bin" --version 2>/dev/null || echo "$bin")"
# --workspace: the same feature set as the workspace test build, so nothing is compiled again.
ACINONYX_CHROMIUM="$bin" cargo test --workspace --release --test browser -- --ignored --nocapture
