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
bin=build/bin
data=${XINS_DATA:-$(cd .. && pwd)/shared/data/ilc20}
[[ -d $data ]] || data=/work/shared/data/ilc20
for b in xinsd xins-survey xins-replay; do
  [[ -x $bin/$b ]] || { echo "soak: no $bin/$b; run make build first" >&2; exit 1; }
done
[[ -f $data/split.tsv ]] || { echo "soak: no recorded data at $data (set XINS_DATA)" >&2; exit 1; }
dir=${SOAK_DIR:-$(mktemp -d /tmp/xins-soak.XXXXXX)}
mkdir -p "$dir"
echo "soak: $minutes min, $sessions sessions, warm-up $warmup min; files in $dir"
head -c 32 /dev/urandom | base64 | tr -d '/+=\n' > "$dir/token"

"$bin/xinsd" --db "$dir/xins.db" --admin-token-file "$dir/token" --grpc-listen 127.0.0.1:0 \
  --http-listen 127.0.0.1:0 --max-sessions $((sessions * 2)) 2> "$dir/xinsd.log" &
pid=$!
trap 'kill $pid 2>/dev/null || true; wait $pid 2>/dev/null || true' EXIT
grpc=
for _ in $(seq 100); do
  grpc=$(grep -o '"grpc":"[^"]*"' "$dir/xinsd.log" | head -1 | cut -d'"' -f4) && [[ -n $grpc ]] && break
  sleep 0.1
done
[[ -n $grpc ]] || { echo "soak: xinsd did not start:" >&2; cat "$dir/xinsd.log" >&2; exit 1; }

echo "soak: importing site2's survey walks (xins-survey import-ilc) ..."
"$bin/xins-survey" import-ilc --server "$grpc" --token-file "$dir/token" --venue site2 \
  --split "$data/split.tsv" --role survey "$data/site2" > "$dir/import.log" 2>&1 \
  || { echo "soak: import failed:" >&2; tail "$dir/import.log" >&2; exit 1; }
mapfile -t traces < <(awk -F'\t' -v d="$data" '$1=="site2" && $4=="test" {
  print d "/" $1 "/" $2 "/traces/" $3 ".txt.gz" }' "$data/split.tsv")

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
