#!/usr/bin/env bash
# Prints the HAProxy (Debian's haproxy 2.6) configuration of xins' balancer:
#   scripts/balancer-config.sh GRPC_BIND HTTP_BIND REPLICA...
# GRPC_BIND and HTTP_BIND are HOST:PORT to listen on; each REPLICA is GRPC_ADDR,HTTP_ADDR of one
# xinsd. gRPC goes through as HTTP/2 on both sides (proto h2), HTTP as HTTP/1.1; replicas that
# fail /healthz (503 while they drain) take no new calls.
#
# The per-address limits stop a flood here, before it reaches a replica (docs/design.md
# "Quotas"): per client address (HAProxy stick tables), its calls in 10 s, its Track and HTTP
# session starts a minute (both transports count together), and its open connections. They
# hold across the replicas, each of which sees only its share of a caller's calls, so their
# defaults sit above one xinsd's own quotas: those refuse first, with their exact reasons.
# Past one, HTTP gets 429 with Retry-After and a JSON error; gRPC gets RESOURCE_EXHAUSTED
# (grpc-status 8) with a retry pushback, which a client may see as CANCELLED (below). The replicas see the client's address in
# X-Forwarded-For: start them with --trusted-proxy set to the balancer's address, so that
# their own per-caller quotas key on the client too.
# The limits' values come from the environment (defaults in brackets):
#   XINS_LB_REQUESTS_PER_10S [3000]  XINS_LB_STARTS_PER_MIN [120]  XINS_LB_CONNS [200]
set -euo pipefail

if (($# < 3)); then
  echo "usage: scripts/balancer-config.sh GRPC_BIND HTTP_BIND GRPC_ADDR,HTTP_ADDR..." >&2
  exit 2
fi
grpc_bind=$1 http_bind=$2
shift 2
requests=${XINS_LB_REQUESTS_PER_10S:-3000}
starts=${XINS_LB_STARTS_PER_MIN:-120}
conns=${XINS_LB_CONNS:-200}

# One server line per replica in each backend; the gRPC one is checked on its HTTP port. A
# replica that fails two checks a second apart (dead, or draining: /healthz 503) is out.
check="inter 1s fall 2 rise 2"
grpc_servers= http_servers=
i=0
for r in "$@"; do
  IFS=, read -r g h <<< "$r"
  grpc_servers+="  server replica$i $g proto h2 check check-proto h1 port ${h##*:} addr ${h%:*} $check"$'\n'
  http_servers+="  server replica$i $h check $check"$'\n'
  i=$((i + 1))
done

cat <<EOF
# Written by scripts/balancer-config.sh; see its header.
global
  log stderr format short local0 notice

defaults
  mode http
  log global
  option httplog
  timeout connect 5s
  # Track streams and long-polls live long; a dead peer is gRPC keepalive's to find.
  timeout client 1h
  timeout server 1h
  timeout tunnel 1h
  timeout http-request 30s
  # A replica that refuses the connection (just died, not yet marked down): the call goes to
  # another one. A Track stream it broke resumes there (TrackStart.resume_*).
  retries 2
  option redispatch

# The stick tables: per client address (IPv6 keys hold IPv4 too), kept 2 minutes after its
# last call.
backend st_calls
  stick-table type ipv6 size 1m expire 2m store http_req_rate(10s),conn_cur
backend st_starts
  stick-table type ipv6 size 1m expire 2m store http_req_rate(60s)

frontend grpc
  bind ${grpc_bind} proto h2
  option forwardfor
  http-request track-sc0 src table st_calls
  # A Track stream's start message first. HAProxy answers a refusal before the request ends
  # and then resets the stream (RST_STREAM CANCEL), so a client may report CANCELLED instead
  # of the RESOURCE_EXHAUSTED it was sent; either way the stream never reaches a replica.
  http-request wait-for-body time 1s at-least 1 if { path /xins.v1.Locator/Track }
  http-request track-sc1 src table st_starts if { path /xins.v1.Locator/Track }
  acl over_calls sc0_http_req_rate(st_calls) gt ${requests}
  acl over_conns sc0_conn_cur(st_calls) gt ${conns}
  acl over_starts sc1_http_req_rate(st_starts) gt ${starts}
  http-request return status 200 hdr grpc-status 8 hdr grpc-message "this address is over the balancer's limit of ${starts} Track streams a minute; retry later" hdr grpc-retry-pushback-ms 10000 if over_starts
  http-request return status 200 hdr grpc-status 8 hdr grpc-message "this address is over the balancer's limit of ${requests} calls in 10 s or ${conns} connections; retry later" hdr grpc-retry-pushback-ms 10000 if over_calls || over_conns
  default_backend grpc_replicas

frontend http
  bind ${http_bind}
  option forwardfor
  http-request track-sc0 src table st_calls
  http-request track-sc1 src table st_starts if { path /v1/sessions } { method POST }
  acl over_calls sc0_http_req_rate(st_calls) gt ${requests}
  acl over_conns sc0_conn_cur(st_calls) gt ${conns}
  acl over_starts sc1_http_req_rate(st_starts) gt ${starts}
  http-request return status 429 content-type application/json hdr Retry-After 10 string "{\"error\":{\"code\":429,\"status\":\"RESOURCE_EXHAUSTED\",\"message\":\"this address is over the balancer's limit of ${starts} new sessions a minute; retry later\"}}" if over_starts
  http-request return status 429 content-type application/json hdr Retry-After 10 string "{\"error\":{\"code\":429,\"status\":\"RESOURCE_EXHAUSTED\",\"message\":\"this address is over the balancer's limit of ${requests} calls in 10 s or ${conns} connections; retry later\"}}" if over_calls || over_conns
  default_backend http_replicas

backend grpc_replicas
  balance roundrobin
  option httpchk GET /healthz
$grpc_servers
backend http_replicas
  balance roundrobin
  option httpchk GET /healthz
$http_servers
EOF
