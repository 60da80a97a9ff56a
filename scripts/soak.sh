#!/usr/bin/env bash
# Soak (issue 7): xinsd under a bounded real-time load for a long time. Replays site2's test
# walks with SESSIONS concurrent full-mode sessions at real-time speed (each round starting
# them over its first 10 s, --ramp 10, as users arrive), round after round,
# for MINUTES, sampling xinsd's RSS every 10 s. Passes when no session failed and the RSS at
# the end (median of the last minute) is at most 5% above the RSS after the warm-up (median of
# the minute after it). Not part of `make test`; needs `make build` and the shared data.
#   scripts/soak.sh [MINUTES=30] [SESSIONS=200] [WARMUP_MINUTES=5]
# Leaves its xinsd log, RSS samples (rss.tsv: seconds, KiB) and replay summaries in
# $SOAK_DIR (default a new directory under /tmp, printed at the start).
set -euo pipefail
cd "$(dirname "$0")/.."
minutes=${1:-30}
sessions=${2:-200}
warmup=${3:-5}
((minutes > warmup + 1)) || { echo "soak: MINUTES must exceed WARMUP_MINUTES + 1" >&2; exit 2; }
XINS_TOOL=soak
. scripts/lib/xinsd.sh
xins_check
dir=${SOAK_DIR:-$(mktemp -d /tmp/xins-soak.XXXXXX)}
mkdir -p "$dir"
echo "soak: $minutes min, $sessions sessions, warm-up $warmup min; files in $dir"
xins_token "$dir/token"
trap xins_stop EXIT
xins_start "$dir/xins.db" "$dir/xinsd.log" "$dir/token" --max-sessions $((sessions * 2)) \
  "${xins_load_flags[@]}"
pid=$xinsd_pid

echo "soak: importing site2's survey walks (xins-survey import-ilc) ..."
xins_import "$data/split.tsv" "$dir/token" "$dir/import.log"
mapfile -t traces < <(xins_traces "$data/split.tsv" test)

t0=$(date +%s)
( while kill -0 $pid 2>/dev/null; do
    echo "$(( $(date +%s) - t0 ))	$(awk '/VmRSS/ {print $2}' /proc/$pid/status)"
    sleep 10
  done ) > "$dir/rss.tsv" &
sampler=$!

end=$((t0 + minutes * 60))
round=0 failed=0
while (( $(date +%s) < end - 30 )); do
  round=$((round + 1))
  left=$(( end - $(date +%s) ))
  len=$(( left < 300 ? left : 300 ))
  "$bin/xins-replay" --server "$grpc" --venue site2 --concurrency "$sessions" --speed realtime \
    --duration "$len" --ramp 10 --mode full "${traces[@]}" 2>> "$dir/replay.err" | tail -1 \
    > "$dir/round-$round.json" || true
  f=$(grep -o '"failed":[0-9]*' "$dir/round-$round.json" | cut -d: -f2)
  p99=$(grep -o '"p99":[0-9.]*' "$dir/round-$round.json" | cut -d: -f2)
  failed=$((failed + ${f:-1}))
  echo "soak: round $round ($len s): failed ${f:-?} sessions, batch p99 ${p99:-?} ms," \
       "RSS $(awk '/VmRSS/ {printf "%.0f MiB", $2 / 1024}' /proc/$pid/status)"
done
kill $sampler 2>/dev/null || true

median() { sort -n | awk '{a[NR] = $1} END {print (NR ? a[int((NR + 1) / 2)] : 0)}'; }
base=$(awk -v a=$((warmup * 60)) -v b=$((warmup * 60 + 60)) '$1 >= a && $1 < b {print $2}' \
       "$dir/rss.tsv" | median)
last=$(awk -v a=$((minutes * 60 - 90)) '$1 >= a {print $2}' "$dir/rss.tsv" | median)
growth=$(awk -v b="$base" -v l="$last" 'BEGIN {printf "%.1f", b ? (l / b - 1) * 100 : 0}')
echo "soak: RSS after warm-up $((base / 1024)) MiB, at the end $((last / 1024)) MiB" \
     "(${growth}%), $failed failed sessions in $round rounds"
if (( failed > 0 )) || awk -v g="$growth" 'BEGIN {exit !(g > 5)}'; then
  echo "soak: FAILED (limits: 0 failed sessions, RSS growth <= 5%)" >&2
  exit 1
fi
echo "soak: ok"
