# Shared by scripts/soak.sh and scripts/eval.sh (sourced from the checkout's top directory,
# after `set -euo pipefail`; XINS_TOOL names the script in messages): the built binaries and
# the recorded data, a token, an xinsd on free ports, site2's survey import and its traces.
bin=build/bin
data=${XINS_DATA:-$(cd .. && pwd)/shared/data/ilc20}
[[ -d $data ]] || data=/work/shared/data/ilc20

xins_fail() { echo "$XINS_TOOL: $*" >&2; exit 1; }

# xins_check: the binaries and the data are there.
xins_check() {
  for b in xinsd xins-survey xins-replay; do
    [[ -x $bin/$b ]] || xins_fail "no $bin/$b; run make build first"
  done
  [[ -f $data/split.tsv ]] || xins_fail "no recorded data at $data (set XINS_DATA)"
}

# xins_token FILE: a random admin token in FILE, unless it has one.
xins_token() {
  [[ -s $1 ]] || head -c 32 /dev/urandom | base64 | tr -d '/+=\n' > "$1"
}

# The per-caller quotas (server/.../peer_limits.h) out of the way: a measurement replays every
# session from this one address, as no visitor would.
xins_load_flags=(--max-sessions-per-peer 100000 --session-starts-per-peer-per-min 1000000
  --requests-per-peer-per-s 1000000 --bytes-per-peer-per-s 1e10)

# xins_start DB LOG TOKEN [XINSD ARGS...]: xinsd on DB with free ports, its log in LOG; sets
# xinsd_pid and grpc (its HOST:PORT) once it listens.
xins_start() {
  local db=$1 log=$2 token=$3
  shift 3
  "$bin/xinsd" --db "$db" --admin-token-file "$token" --grpc-listen 127.0.0.1:0 \
    --http-listen 127.0.0.1:0 "$@" 2> "$log" &
  xinsd_pid=$!
  grpc=
  for _ in $(seq 200); do
    grpc=$(grep -o '"grpc":"[^"]*"' "$log" | head -1 | cut -d'"' -f4) && [[ -n $grpc ]] && break
    sleep 0.1
  done
  [[ -n $grpc ]] || { cat "$log" >&2; xins_fail "xinsd did not start (its log above)"; }
}

# xins_stop: ends the xinsd that xins_start started (SIGTERM, then waits).
xins_stop() {
  if [[ -n ${xinsd_pid:-} ]]; then
    kill "$xinsd_pid" 2>/dev/null || true
    wait "$xinsd_pid" 2>/dev/null || true
  fi
  xinsd_pid=
}

# xins_import SPLIT TOKEN LOG: site2 from SPLIT's survey role into the running xinsd.
xins_import() {
  "$bin/xins-survey" import-ilc --server "$grpc" --token-file "$2" --venue site2 \
    --split "$1" --role survey "$data/site2" > "$3" 2>&1 \
    || { tail "$3" >&2; xins_fail "import failed (the end of its log above)"; }
}

# xins_traces SPLIT ROLE: the paths of site2's traces of ROLE in SPLIT, one a line.
xins_traces() {
  awk -F'\t' -v d="$data" -v r="$2" '$1 == "site2" && $4 == r {
    print d "/" $1 "/" $2 "/traces/" $3 ".txt.gz" }' "$1"
}
