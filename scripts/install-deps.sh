#!/usr/bin/env bash
# The single list of Debian (bookworm) packages xins needs to build, run and test.
# Used by `make`, `.ci/run` and docker/Dockerfile. Idempotent: installs only what is missing.
#   scripts/install-deps.sh            build + test packages
#   scripts/install-deps.sh --runtime  only what a running xinsd needs (for the Docker runtime stage)
set -euo pipefail

BUILD_PKGS=(
  build-essential cmake pkg-config
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libeigen3-dev libboost-dev libsqlite3-dev zlib1g-dev nlohmann-json3-dev libcli11-dev libssl-dev openssl
  libhiredis-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 python3-grpcio python3-grpc-tools python3-protobuf curl
  python3-pkg-resources python3-yaml
  chromium python3-websocket
  clang libclang-rt-14-dev
  haproxy redis-server
  mount
)
# Why each test-only package is here (what imports or runs it):
#   python3-grpcio, python3-grpc-tools, python3-protobuf  clients/python, tests/integration (grpc,
#                          grpc_tools.protoc, google.protobuf)
#   python3-pkg-resources  grpc_tools/protoc.py imports pkg_resources, and Debian's
#                          python3-grpc-tools does not depend on the package that ships it
#   python3-websocket      viewer_browser_test.py (the DevTools protocol)
#   python3-yaml           deploy_files_test.py (docker/compose.yaml)
#   chromium               viewer_browser_test.py (headless browser)
#   curl                   scripts/run-demo.sh, http tests;  openssl  tls_test.py (certificates)
#   mount                  faults_test.py (tmpfs / read-only bind mounts; in minbase already)
#   clang, libclang-rt-14-dev  make test-sanitize, make test-tsan, make fuzz
#   haproxy                balancer_test.py (scripts/balancer-config.sh in front of xinsd),
#                          scripts/fleet.sh
#   redis-server           scripts/fleet.sh, the fleet tests (the fleet's shared state)
RUNTIME_PKGS=(
  libgrpc++1.51 libgrpc29 libprotobuf32 libsqlite3-0 zlib1g libssl3 libhiredis0.14
  ca-certificates curl
)

pkgs=("${BUILD_PKGS[@]}")
[[ "${1:-}" == "--runtime" ]] && pkgs=("${RUNTIME_PKGS[@]}")

missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#pkgs[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "install-deps: need root (or sudo) to install: ${missing[*]}" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
