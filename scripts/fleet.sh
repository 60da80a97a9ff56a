#!/usr/bin/env bash
# A whole xins fleet on this machine's loopback (docs/design.md, "The fleet"):
#   scripts/fleet.sh up N DIR [-- XINSD FLAGS...]   Redis, the admin xinsd, N replicas, HAProxy
#   scripts/fleet.sh down DIR                       stops everything `up` started in DIR
#   scripts/fleet.sh restart DIR PART               PART replica-I or redis: SIGTERM (if it
#                                                   runs), then start it again, same port(s)
#
# `up` installs what is missing (scripts/install-deps.sh), builds xinsd if it is not built,
# and starts each part on free ports with its state and log in DIR: Redis (bound to loopback,
# with a password from DIR/redis-password), the admin instance (takes MapAdmin writes and
# announces them on Redis), N replicas (copy the admin's maps; --trusted-proxy the balancer)
# and HAProxy in front of the replicas (scripts/balancer-config.sh; XINS_LB_* set its limits).
# Every xinsd checkpoints its Track sessions in Redis, sealed with the key in
# DIR/checkpoint-key, so a session resumes on any replica. XINSD FLAGS go to every xinsd.
# Once every part is healthy it prints one JSON line per part (also kept in DIR/fleet.jsonl)
# and returns; outside tools rely on these lines:
#   {"part":"redis","port":P,"pid":PID,"password_file":"DIR/redis-password"}
#   {"part":"admin","pid":PID,"grpc":"127.0.0.1:P","http":"127.0.0.1:P","token_file":"DIR/admin-token"}
#   {"part":"replica","index":I,"pid":PID,"grpc":"127.0.0.1:P","http":"127.0.0.1:P"}  (one per replica)
#   {"part":"balancer","pid":PID,"grpc":"127.0.0.1:P","http":"127.0.0.1:P"}
# Progress and errors go to stderr. The replicas use the admin's token (DIR/admin-token).
# XINS_BIN names the directory of xinsd (default build/bin, built if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${XINS_BIN:-build/bin}

fail() { echo "fleet.sh: $*" >&2; exit 1; }
usage() {
  echo "usage: scripts/fleet.sh up N DIR [-- XINSD FLAGS...] | down DIR | restart DIR PART" >&2
  exit 2
}

# A free loopback TCP port (the kernel picks it; nothing holds it afterwards).
free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# wait_for WHAT SECONDS CMD...: retries CMD every 0.1 s until it succeeds.
wait_for() {
  local what=$1 tries=$(($2 * 10))
  shift 2
  for _ in $(seq "$tries"); do
    "$@" > /dev/null 2>&1 && return 0
    sleep 0.1
  done
  fail "$what did not come up; see its log in $dir"
}

emit() { echo "$1" >> "$dir/fleet.jsonl"; }

# start_redis: Redis on redis_port with DIR's password, loopback only; sets redis_pid.
start_redis() {
  mkdir -p "$dir/redis"
  cat > "$dir/redis.conf" <<EOF
# Written by scripts/fleet.sh. Loopback only, with a password; the session checkpoints are
# short-lived, so nothing is saved to disk.
bind 127.0.0.1 -::1
protected-mode yes
port $redis_port
requirepass $(cat "$dir/redis-password")
dir $dir/redis
save ""
appendonly no
EOF
  redis-server "$dir/redis.conf" < /dev/null >> "$dir/redis.log" 2>&1 &
  redis_pid=$!
  echo "$redis_pid" >> "$dir/pids"
  REDISCLI_AUTH=$(cat "$dir/redis-password") wait_for redis 20 \
    redis-cli -h 127.0.0.1 -p "$redis_port" ping
}

# start_xinsd NAME GRPC HTTP [FLAGS...]: an xinsd on those addresses (port 0: a free one),
# logging to DIR/NAME.log (appended); sets pid, grpc and http once it listens.
start_xinsd() {
  local name=$1 grpc_at=$2 http_at=$3 before
  shift 3
  before=$(grep -c '"msg":"listening"' "$dir/$name.log" 2> /dev/null || true)
  "$bin/xinsd" --db "$dir/$name.db" --admin-token-file "$dir/admin-token" \
    --grpc-listen "$grpc_at" --http-listen "$http_at" --redis "127.0.0.1:$redis_port" \
    --redis-password-file "$dir/redis-password" --checkpoint-key-file "$dir/checkpoint-key" \
    "$@" "${xinsd_flags[@]}" < /dev/null > /dev/null 2>> "$dir/$name.log" &
  pid=$!
  echo "$pid" >> "$dir/pids"
  grpc= http=
  for _ in $(seq 1200); do  # a replica first copies the maps: up to 2 minutes
    local line
    line=$(grep '"msg":"listening"' "$dir/$name.log" | tail -n +$((${before:-0} + 1)) | head -1 || true)
    if [[ -n $line ]]; then
      grpc=$(grep -o '"grpc":"[^"]*"' <<< "$line" | cut -d'"' -f4)
      http=$(grep -o '"http":"[^"]*"' <<< "$line" | cut -d'"' -f4)
      break
    fi
    kill -0 "$pid" 2> /dev/null || break
    sleep 0.1
  done
  [[ -n $grpc ]] || { tail -5 "$dir/$name.log" >&2; fail "$name did not start (its log: $dir/$name.log)"; }
  wait_for "$name" 30 curl -fsS "http://$http/healthz"
}

# A replica's own flags, besides every xinsd's: its map source (the admin's gRPC address).
replica_flags() { echo --map-source "$1" --trusted-proxy 127.0.0.1/32; }

up() {
  (($# >= 2)) || usage
  local n=$1
  dir=$2
  shift 2
  [[ $n =~ ^[1-9][0-9]*$ ]] || fail "N must be a number of replicas, 1 or more (got '$n')"
  xinsd_flags=()
  if (($# > 0)); then
    [[ $1 == -- ]] || usage
    shift
    xinsd_flags=("$@")
  fi
  [[ -e $dir/pids ]] && fail "$dir holds a fleet already; run scripts/fleet.sh down $dir first"
  scripts/install-deps.sh >&2
  if [[ ! -x $bin/xinsd ]]; then
    [[ -z ${XINS_BIN:-} ]] || fail "no xinsd in XINS_BIN=$XINS_BIN"
    make build >&2
  fi
  mkdir -p "$dir"
  dir=$(cd "$dir" && pwd)
  : > "$dir/pids"
  : > "$dir/fleet.jsonl"
  trap 'echo "fleet.sh: stopping what was started" >&2; down "$dir"' EXIT  # on any failure
  umask 077
  for secret in admin-token redis-password checkpoint-key; do
    [[ -s $dir/$secret ]] || head -c 32 /dev/urandom | base64 | tr -d '/+=\n' > "$dir/$secret"
  done
  : > "$dir/xinsd-flags"
  ((${#xinsd_flags[@]} == 0)) || printf '%s\n' "${xinsd_flags[@]}" > "$dir/xinsd-flags"

  echo "fleet.sh: starting redis" >&2
  redis_port=$(free_port)
  start_redis
  emit "{\"part\":\"redis\",\"port\":$redis_port,\"pid\":$redis_pid,\"password_file\":\"$dir/redis-password\"}"

  echo "fleet.sh: starting the admin instance" >&2
  start_xinsd admin 127.0.0.1:0 127.0.0.1:0
  local admin_grpc=$grpc
  emit "{\"part\":\"admin\",\"pid\":$pid,\"grpc\":\"$grpc\",\"http\":\"$http\",\"token_file\":\"$dir/admin-token\"}"

  local replicas=() i
  for ((i = 0; i < n; i++)); do
    echo "fleet.sh: starting replica $i" >&2
    # shellcheck disable=SC2046
    start_xinsd "replica-$i" 127.0.0.1:0 127.0.0.1:0 $(replica_flags "$admin_grpc")
    replicas+=("$grpc,$http")
    emit "{\"part\":\"replica\",\"index\":$i,\"pid\":$pid,\"grpc\":\"$grpc\",\"http\":\"$http\"}"
  done

  echo "fleet.sh: starting the balancer" >&2
  local lb_grpc=127.0.0.1:$(free_port) lb_http=127.0.0.1:$(free_port)
  scripts/balancer-config.sh "$lb_grpc" "$lb_http" "${replicas[@]}" > "$dir/haproxy.cfg"
  haproxy -db -f "$dir/haproxy.cfg" < /dev/null > "$dir/haproxy.log" 2>&1 &
  local lb_pid=$!
  echo "$lb_pid" >> "$dir/pids"
  wait_for balancer 30 curl -fsS "http://$lb_http/healthz"
  emit "{\"part\":\"balancer\",\"pid\":$lb_pid,\"grpc\":\"$lb_grpc\",\"http\":\"$lb_http\"}"
  trap - EXIT
  cat "$dir/fleet.jsonl"
}

# part_field PART FIELD: a field of PART's line in DIR/fleet.jsonl (PART: admin, redis,
# balancer, replica-I).
part_field() {
  python3 -c '
import json, sys
path, part, field = sys.argv[1:]
for line in open(path):
    p = json.loads(line)
    if p["part"] + ("-%d" % p["index"] if "index" in p else "") == part:
        print(p[field])
        sys.exit(0)
sys.exit("fleet.sh: no part %s in %s" % (part, path))' "$dir/fleet.jsonl" "$1" "$2"
}

# set_pid PART OLD NEW: PART's pid, in DIR/pids and DIR/fleet.jsonl.
set_pid() {
  sed -i "/^$2\$/d" "$dir/pids"
  python3 -c '
import json, sys
path, part, pid = sys.argv[1:]
lines = [json.loads(l) for l in open(path)]
for p in lines:
    if p["part"] + ("-%d" % p["index"] if "index" in p else "") == part:
        p["pid"] = int(pid)
open(path, "w").write("".join(json.dumps(p, separators=(",", ":")) + "\n" for p in lines))
' "$dir/fleet.jsonl" "$1" "$3"
}

restart() {
  (($# == 2)) || usage
  dir=$(cd "$1" && pwd)
  local part=$2 old
  [[ -f $dir/pids ]] || fail "no fleet in $dir (no $dir/pids)"
  [[ $part == redis || $part =~ ^replica-[0-9]+$ ]] || fail "PART is replica-I or redis, not '$part'"
  old=$(part_field "$part" pid)
  kill -TERM "$old" 2> /dev/null || true
  for _ in $(seq 300); do kill -0 "$old" 2> /dev/null || break; sleep 0.1; done
  kill -KILL "$old" 2> /dev/null || true
  redis_port=$(part_field redis port)
  if [[ $part == redis ]]; then
    start_redis
    set_pid redis "$old" "$redis_pid"
  else
    mapfile -t xinsd_flags < "$dir/xinsd-flags"
    # shellcheck disable=SC2046
    start_xinsd "$part" "$(part_field "$part" grpc)" "$(part_field "$part" http)" \
      $(replica_flags "$(part_field admin grpc)")
    set_pid "$part" "$old" "$pid"
  fi
  echo "fleet.sh: restarted $part" >&2
}

down() {
  (($# == 1)) || usage
  dir=$1
  [[ -f $dir/pids ]] || fail "no fleet in $dir (no $dir/pids)"
  local pids=() p
  mapfile -t pids < <(tac "$dir/pids")  # the balancer first, redis last
  for p in "${pids[@]}"; do kill -TERM "$p" 2> /dev/null || true; done
  for _ in $(seq 150); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2> /dev/null && alive=1; done
    ((alive)) || break
    sleep 0.1
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2> /dev/null || true; done
  rm -f "$dir/pids"
  echo "fleet.sh: stopped the fleet in $dir" >&2
}

case "${1:-}" in
  up) shift; up "$@" ;;
  down) shift; down "$@" ;;
  restart) shift; restart "$@" ;;
  *) usage ;;
esac
