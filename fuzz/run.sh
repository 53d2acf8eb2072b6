#!/usr/bin/env bash
# Fuzzes every parser for SECONDS each (default 6) and prints executions, time, crashes and the largest
# peak heap per execution for each target. Corpora start from the committed synthetic seeds (seeds/), the
# reader fixtures of acinonyx-io and, when DATA (default ../../shared/data beside the repository) exists,
# real files copied from it at run time (never committed). Crashes land in artifacts/<target>/.
#
# Builds with plain cargo on stable Rust: the flags below are cargo-fuzz's coverage instrumentation
# without a sanitizer (`cargo fuzz build -s none`), so neither nightly nor cargo-fuzz is needed; the
# release profile of fuzz/Cargo.toml keeps debug assertions and overflow checks on.
#
# Usage: fuzz/run.sh [SECONDS] [DATA]      e.g. fuzz/run.sh 3600 for a long run (DATA relative to the
# current folder)
set -euo pipefail
secs="${1:-6}"
# DATA is resolved from the caller's folder (before the cd below); the default from this script's.
data=""
if [ -n "${2:-}" ]; then
  data="$(cd "$2" 2>/dev/null && pwd || echo "$2")"
fi
cd "$(dirname "$0")"
data="${data:-../../shared/data}"
triple="$(rustc -vV | sed -n 's/^host: //p')"
targets=(dlc_csv dlc_h5 points_csv kinetic_csv scene_json metadata_json skeleton_toml skeleton_json prior_file states_csv anipose_toml)

export RUSTFLAGS="--cfg fuzzing -Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares -Cllvm-args=-sanitizer-coverage-stack-depth"
cargo build --release --locked --target "$triple" --bins 2>&1 | tail -n 3

fixtures=../crates/acinonyx-io/tests/fixtures
seed() { # seed TARGET FILE...
  local t="$1"; shift
  for f in "$@"; do [ -f "$f" ] && cp "$f" "corpus/$t/$(echo "$f" | tr '/' '_')" || true; done
}
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t" "artifacts/$t"
  cp seeds/"$t"/* "corpus/$t/" 2>/dev/null || true
done
seed dlc_csv "$fixtures"/*.csv
seed dlc_h5 "$fixtures"/*.h5
if [ -d "$data" ]; then
  seed dlc_csv "$data"/lily/dlc/cam1.csv
  seed dlc_h5 "$data"/lily/dlc/cam1.h5
  seed points_csv "$data"/testset/*/points2d/cam1.csv
  seed kinetic_csv "$data"/kinetic/*/meas2d_recovered.csv
  seed scene_json "$data"/lily/extrinsic_calib/*.json "$data"/testset/*/extrinsic_calib/*.json
  seed metadata_json "$data"/lily/metadata.json "$data"/testset/*/metadata.json
  seed states_csv "$data"/priors/dataset_full_pose.csv
else
  echo "($data not found: synthetic seeds only)"
fi

printf '%-14s %12s %8s %8s %14s\n' target executions seconds crashes "peak/exec (B)"
status=0
for t in "${targets[@]}"; do
  log="artifacts/$t/last-run.log"
  set +e
  "./target/$triple/release/$t" "corpus/$t" -max_total_time="$secs" -rss_limit_mb=2048 \
    -max_len=262144 -print_final_stats=1 -artifact_prefix="artifacts/$t/" >"$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  peak=$(sed -n 's/^peak-per-exec: \([0-9]*\) bytes.*/\1/p' "$log" | tail -n 1)
  crashes=$(ls "artifacts/$t" | grep -c -E '^(crash|oom|timeout|leak)-' || true)
  printf '%-14s %12s %8s %8s %14s\n' "$t" "${execs:-?}" "$secs" "$crashes" "${peak:-0}"
  if [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ]; then
    status=1
    echo "  $t: fuzzer exit $rc; see $log and artifacts/$t/" >&2
    tail -n 30 "$log" >&2
  fi
done
exit "$status"
