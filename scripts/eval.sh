#!/usr/bin/env bash
# The measurements behind docs/results.md's figures, repeatable: site2's heat maps imported from
# a split's survey role once (cached), then each run on a fresh copy of that store with its own
# xinsd, so that no device state carries over from run to run. Not part of `make test`; needs
# `make build` and the shared data.
#   scripts/eval.sh accuracy [--split FILE] [--role ROLE] [REPLAY ARGS...]
#       replays the role's traces (default: split.tsv's test role) one session at a time at
#       full speed, prints xinsd's CPU seconds and ../shared/tools/score-estimates' summary and
#       time bands, of the live estimates and of each session's final smoothed trajectory
#       (e.g. --mode full --seed 1; --mode wifi_only)
#   scripts/eval.sh covered [REPLAY ARGS...]
#       accuracy on split-covered.tsv's test role (walks over surveyed ground); with
#       --destination (e.g. last-waypoint) also the replay's guidance counts
#   scripts/eval.sh load N [REPLAY ARGS...]
#       N real-time full-mode sessions for 60 s on the test traces (e.g. --ramp 10), prints the
#       replay's summary line, xinsd's CPU seconds and peak RSS, and the client's CPU
#   scripts/eval.sh val-splits DIR [SPLIT]
#       writes DIR/NAME-v1.tsv and NAME-v2.tsv (NAME: SPLIT's file name without .tsv; default
#       split.tsv): SPLIT with every 5th survey trace of a floor (from the 1st, from the 3rd) in
#       a `val` role, for tuning on held-out survey walks (heat maps from the rest:
#       --split DIR/split-v1.tsv --role val)
#   scripts/eval.sh report [OUT]
#       runs all of docs/results.md's measurements one after another (covered and accuracy:
#       wifi_only, full seeds 1-5, full seeds 1-5 from the first waypoint; xins-ins-eval;
#       map_bench's filter kernel; load 1000 --ramp 10) and writes OUT (default
#       docs/results.md, relative to the checkout) from their output (scripts/lib/report.py);
#       about 6 minutes on 2 cores, progress on stderr
# Files (stores, logs, estimates) in $EVAL_DIR (default /tmp/xins-eval); $XINSD_ARGS adds flags
# to the measured xinsd (e.g. XINSD_ARGS="--worker-threads 4"); $XINS_BIN runs the binaries
# from another directory than build/bin (report runs on a copy, so a rebuild cannot mix builds).
set -euo pipefail
cd "$(dirname "$0")/.."
XINS_TOOL=eval
. scripts/lib/xinsd.sh
bin=${XINS_BIN:-$bin}
scorer=${XINS_SCORER:-$(dirname "$data")/../tools/score-estimates}
dir=${EVAL_DIR:-/tmp/xins-eval}
mkdir -p "$dir"
xins_check
xins_token "$dir/token"
trap xins_stop EXIT

# start_xinsd DB: xinsd on DB (its log DB.log), then waits for its venues to load.
start_xinsd() {
  # shellcheck disable=SC2086  # XINSD_ARGS: more xinsd flags, split on spaces
  xins_start "$1" "$1.log" "$dir/token" --max-sessions 100000 --max-sessions-per-client 100000 \
    "${xins_load_flags[@]}" ${XINSD_ARGS:-}
  for _ in $(seq 300); do grep -q '"venue loaded"' "$1.log" && return; sleep 0.1; done
}
cpu_s() { awk '{printf "%.2f", ($14 + $15) / 100}' "/proc/$xinsd_pid/stat"; }
# store SPLIT: the cached store with site2 imported from SPLIT's survey role; prints its path.
store() {
  local split=$1 db
  db="$dir/site2-$(md5sum < "$split" | cut -c1-12).db"
  if [[ ! -f $db ]]; then
    echo "eval: importing site2's survey role of $split into $db ..." >&2
    xins_start "$db.tmp" "$db.tmp.log" "$dir/token"
    xins_import "$split" "$dir/token" "$db.import.log"
    xins_stop
    for s in -wal -shm ""; do [[ -f $db.tmp$s ]] && mv "$db.tmp$s" "$db$s"; done
  fi
  echo "$db"
}
# fresh SPLIT: a copy of store SPLIT to run on; prints its path.
fresh() {
  local src run
  src=$(store "$1")
  run="$dir/run-$$.db"
  rm -f "$run" "$run-wal" "$run-shm"
  [[ -f $src-wal ]] && cp "$src-wal" "$run-wal"
  cp "$src" "$run"
  echo "$run"
}

cmd=${1:-}
shift || true
if [[ $cmd == covered ]]; then
  cmd=accuracy
  set -- --split "$data/split-covered.tsv" --role test "$@"
fi
case $cmd in
  accuracy)
    split=$data/split.tsv role=test
    while [[ $# -gt 0 ]]; do
      case $1 in
        --split) split=$2; shift 2 ;;
        --role) role=$2; shift 2 ;;
        *) break ;;
      esac
    done
    mapfile -t tr < <(xins_traces "$split" "$role")
    [[ ${#tr[@]} -gt 0 ]] || { echo "eval: $split lists no site2 trace of role '$role'" >&2; exit 2; }
    db=$(fresh "$split")
    start_xinsd "$db"
    out="$dir/estimates-$$.jsonl"
    smoothed="$dir/smoothed-$$.jsonl"
    "$bin/xins-replay" --server "$grpc" --venue site2 --concurrency 1 --speed max --out "$out" \
      --smoothed-out "$smoothed" "$@" "${tr[@]}" > "$out.log" 2>&1 \
      || { echo "eval: replay failed:" >&2; tail "$out.log" >&2; exit 1; }
    echo "xinsd_cpu_s=$(cpu_s) traces=${#tr[@]} estimates=$out smoothed=$smoothed"
    # A guided replay (--destination) counts its guidance in the replay's summary.
    grep -o '"guidance":{[^}]*}' "$out.log" || true
    xins_stop
    echo "live:"
    "$scorer" "$out" "$data/site2" --split "$split" --role "$role" --bands | tail -2
    if [[ -s $smoothed ]]; then
      echo "smoothed (the final trajectory of each session):"
      "$scorer" "$smoothed" "$data/site2" --split "$split" --role "$role" --bands | tail -2
    fi
    rm -f "$db" "$db-wal" "$db-shm" "$db.log"
    ;;
  load)
    n=${1:?usage: scripts/eval.sh load N [REPLAY ARGS...]}
    shift
    db=$(fresh "$data/split.tsv")
    start_xinsd "$db"
    mapfile -t tr < <(xins_traces "$data/split.tsv" test)
    c0=$(cpu_s)
    /usr/bin/time -f 'client_cpu_s=%U+%S' -o "$db.time" "$bin/xins-replay" --server "$grpc" \
      --venue site2 --concurrency "$n" --speed realtime --duration 60 --mode full "$@" \
      "${tr[@]}" > "$db.replay" 2> "$db.replay.err" \
      || { echo "eval: replay failed:" >&2; tail "$db.replay.err" >&2; exit 1; }
    c1=$(cpu_s)
    tail -1 "$db.replay"
    echo "xinsd_cpu_s=$(awk -v a="$c0" -v b="$c1" 'BEGIN { printf "%.2f", b - a }') peak_rss_mib=$(awk '/VmHWM/ {printf "%.0f", $2 / 1024}' "/proc/$xinsd_pid/status") $(cat "$db.time")"
    xins_stop
    rm -f "$db" "$db-wal" "$db-shm" "$db".*
    ;;
  report)
    exec python3 scripts/lib/report.py "${1:-docs/results.md}"
    ;;
  val-splits)
    out=${1:?usage: scripts/eval.sh val-splits DIR [SPLIT]}
    src=${2:-$data/split.tsv}
    [[ -f $src ]] || { echo "eval: no split file $src" >&2; exit 2; }
    name=$(basename "$src" .tsv)
    mkdir -p "$out"
    for v in 1 2; do
      awk -F'\t' -v OFS='\t' -v off=$(( v == 1 ? 0 : 2 )) 'NR == 1 { print; next }
        $4 == "survey" { c[$2]++; if ((c[$2] - 1) % 5 == off) $4 = "val" } { print }' \
        "$src" > "$out/$name-v$v.tsv"
    done
    echo "eval: $out/$name-v1.tsv, $out/$name-v2.tsv"
    ;;
  *)
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//' >&2
    exit 2
    ;;
esac
