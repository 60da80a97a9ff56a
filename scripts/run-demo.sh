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

ADMIN=("$BIN/xins-admin" --server "$GRPC" --token-file var/admin-token)
if ! "${ADMIN[@]}" get demo >/dev/null 2>&1; then
  "${ADMIN[@]}" create demo "Demo venue" "Seeded by make run" >/dev/null
  "${ADMIN[@]}" publish demo "make run seed" >/dev/null
  echo "make run: seeded venue 'demo'"
fi
cat <<MSG
make run: xinsd is up (pid $pid)
  gRPC     $GRPC   (xins.v1.Locator, xins.v1.MapAdmin, reflection)
  HTTP     http://$HTTP/healthz  http://$HTTP/metrics
  token    $(pwd)/var/admin-token   e.g. curl -H "authorization: Bearer \$(cat var/admin-token)" http://$HTTP/v1/venues
  database $(pwd)/var/xins.db
Press Ctrl-C to stop.
MSG
wait $pid
