#!/usr/bin/env bash
# `make run`: start xinsd on its defaults with the SQLite file under var/, create the admin
# token if there is none, and seed a demo venue. Ctrl-C (SIGINT) stops it cleanly.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=build/bin
mkdir -p var
if [[ ! -s var/admin-token ]]; then
  (umask 077; head -c 32 /dev/urandom | base64 | tr -d '/+=\n' > var/admin-token)
  echo "make run: wrote a new admin token to $(pwd)/var/admin-token"
fi
HTTP=${XINS_HTTP:-127.0.0.1:8080}
GRPC=${XINS_GRPC:-127.0.0.1:50051}

"$BIN/xinsd" --db var/xins.db --grpc-listen "$GRPC" --http-listen "$HTTP" \
  --admin-token-file var/admin-token &
pid=$!
trap 'kill -INT $pid 2>/dev/null || true; wait $pid' INT TERM

for _ in $(seq 100); do
  curl -sf "http://$HTTP/healthz" >/dev/null 2>&1 && break
  kill -0 $pid 2>/dev/null || { wait $pid; exit $?; }
  sleep 0.1
done

# The demo venue is the simulator's (clients/sim): the XINS paper's 5.35 m x 13.35 m block
# with a corridor around it, two floors, WiFi APs; surveyed by six simulated walks.
SURVEY=("$BIN/xins-survey" --server "$GRPC" --token-file var/admin-token)
DEMO=var/demo-venue
if ! "${SURVEY[@]}" get demo 2>/dev/null | grep -q '"publishedVersion": *"[1-9]'; then
  echo "make run: simulating and surveying the demo venue into $DEMO ..."
  rm -rf "$DEMO" && "$BIN/xins-sim" venue "$DEMO" >/dev/null
  for s in 1 2 3 4 5 6; do
    dir=$([ $((s % 2)) = 0 ] && echo cw || echo ccw)
    "$BIN/xins-sim" walk --seed $((100 + s)) --placement hand --direction "$dir" --laps 2 \
      --out "$DEMO/F1/traces/survey-$s.txt.gz" --truth "$DEMO/survey-$s.truth.jsonl" >/dev/null
  done
  "${SURVEY[@]}" import-ilc --venue demo --name "Demo venue (simulated)" "$DEMO" >/dev/null
  echo "make run: seeded venue 'demo'"
fi
# A simulated walker streams in real time, looping, so there is a live session to watch.
mkdir -p var/demo-walk/F1/traces
[[ -f var/demo-walk/F1/traces/demo-walker.txt.gz ]] ||
  "$BIN/xins-sim" walk --seed 7 --placement hand --direction cw --laps 3 \
    --out var/demo-walk/F1/traces/demo-walker.txt.gz --truth var/demo-walk/truth.jsonl >/dev/null
"$BIN/xins-replay" --server "$GRPC" --venue demo --speed realtime --duration 86400 \
  var/demo-walk/F1/traces/demo-walker.txt.gz >/dev/null 2>&1 &
walker=$!
trap 'kill $walker 2>/dev/null || true; kill -INT $pid 2>/dev/null || true; wait $pid' INT TERM
cat <<MSG
make run: xinsd is up (pid $pid)
  gRPC     $GRPC   (xins.v1.Locator, xins.v1.MapAdmin, reflection)
  HTTP     http://$HTTP/healthz  http://$HTTP/metrics
  token    $(pwd)/var/admin-token   e.g. curl -H "authorization: Bearer \$(cat var/admin-token)" http://$HTTP/v1/venues
  database $(pwd)/var/xins.db
  demo     venue 'demo' (simulated), a simulated walker streaming in real time
Press Ctrl-C to stop.
MSG
wait $pid
