#!/usr/bin/env bash
# `make fuzz`: run each libFuzzer target of BUILD_DIR (tests/fuzz, built with -DXINS_FUZZ=ON)
# for SECONDS, starting from the seed corpus xins-fuzz-seeds writes from the recorded data.
# New coverage accumulates in BUILD_DIR/fuzz/corpus/<target>; a crash is written to
# BUILD_DIR/fuzz/artifacts/ and fails the run: copy it into tests/fuzz/regress/<target>/ (a
# regression test from then on) and fix the bug.
#   scripts/fuzz.sh BUILD_DIR SECONDS [TARGET...]
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:?usage: scripts/fuzz.sh BUILD_DIR SECONDS [TARGET...]}
seconds=${2:?usage: scripts/fuzz.sh BUILD_DIR SECONDS [TARGET...]}
shift 2
targets=("$@")
((${#targets[@]})) || targets=(trace_reader geojson_import session admin_upload http)
fuzz=$dir/fuzz
[[ -x $fuzz/xins-fuzz-seeds ]] || { echo "fuzz: no $fuzz/xins-fuzz-seeds; run make fuzz" >&2; exit 1; }
[[ -d $fuzz/seeds ]] || "$fuzz/xins-fuzz-seeds" "$fuzz/seeds"
mkdir -p "$fuzz/artifacts"
export TMPDIR=${TMPDIR:-/tmp}
failed=()
for t in "${targets[@]}"; do
  mkdir -p "$fuzz/corpus/$t"
  log=$fuzz/$t.log
  echo "fuzz: $t for ${seconds}s (log $log)"
  # -rss_limit_mb: the session and http targets keep a venue and engines in memory.
  if "$fuzz/${t}_fuzz" -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=4096 \
      -timeout=30 -artifact_prefix="$fuzz/artifacts/$t-" "$fuzz/corpus/$t" "$fuzz/seeds/$t" \
      >"$log" 2>&1; then
    execs=$(grep -m1 '^stat::number_of_executed_units' "$log" | awk '{print $2}')
    rate=$(grep -m1 '^stat::average_exec_per_sec' "$log" | awk '{print $2}')
    cov=$(grep -E '^#[0-9]+' "$log" | tail -1 | grep -oE 'cov: [0-9]+' || true)
    echo "fuzz: $t ok: $execs executions ($rate/s), $cov, corpus $(ls "$fuzz/corpus/$t" | wc -l) files"
  else
    echo "fuzz: $t FAILED; the end of $log:" >&2
    tail -40 "$log" >&2
    failed+=("$t")
  fi
done
if ((${#failed[@]})); then
  echo "fuzz: failures in ${failed[*]}; the inputs are in $fuzz/artifacts/" >&2
  exit 1
fi
