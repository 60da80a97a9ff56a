# xinsd image: multi-stage build on Debian bookworm, using the project's single package list
# (scripts/install-deps.sh). Not exercised on our machines (no Docker engine runs there).
#   docker build -f docker/Dockerfile -t xins .
FROM debian:bookworm AS build
WORKDIR /src
COPY scripts/install-deps.sh scripts/install-deps.sh
RUN scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DXINS_BUILD_TESTS=OFF \
 && cmake --build build -j"$(nproc)" --target xinsd xins-survey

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
