# xinsd image: multi-stage build on Debian bookworm, using the project's single package list
# (scripts/install-deps.sh). Not exercised on our machines (no Docker engine runs there).
#   docker build -f docker/Dockerfile -t xins .    (the last stage: xinsd)
# docker/compose.yaml builds the balancer stage too.
FROM debian:bookworm AS build
WORKDIR /src
COPY scripts/install-deps.sh scripts/install-deps.sh
RUN scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DXINS_BUILD_TESTS=OFF \
 && cmake --build build -j"$(nproc)" --target xinsd xins-survey

# The fleet's balancer (docker/compose.yaml): Debian's HAProxy 2.6 with the configuration of
# scripts/balancer-config.sh, written at start from the command's addresses:
#   GRPC_BIND HTTP_BIND REPLICA_GRPC,REPLICA_HTTP...
FROM debian:bookworm-slim AS balancer
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends haproxy \
 && rm -rf /var/lib/apt/lists/*
COPY scripts/balancer-config.sh /usr/local/bin/balancer-config.sh
USER haproxy
ENTRYPOINT ["sh", "-c", "balancer-config.sh \"$@\" > /tmp/haproxy.cfg && exec haproxy -db -f /tmp/haproxy.cfg", "balancer"]

FROM debian:bookworm-slim AS runtime
COPY scripts/install-deps.sh /usr/local/lib/xins/install-deps.sh
RUN /usr/local/lib/xins/install-deps.sh --runtime && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/bin/xinsd /src/build/bin/xins-survey /usr/local/bin/
RUN useradd --system --home /var/lib/xins xins && mkdir -p /var/lib/xins && chown xins /var/lib/xins
USER xins
VOLUME /var/lib/xins
EXPOSE 50051 8080
HEALTHCHECK CMD curl -sf http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["xinsd", "--db", "/var/lib/xins/xins.db", "--grpc-listen", "0.0.0.0:50051", \
            "--http-listen", "0.0.0.0:8080", "--admin-token-file", "/run/secrets/xins_admin_token"]

