# The xins fleet for a real deployment, one container per part: what scripts/fleet.sh starts
# on one machine (docs/design.md, "The fleet"). From the repository root:
#   mkdir -p docker/secrets && for s in admin-token redis-password checkpoint-key; do
#     head -c 32 /dev/urandom | base64 | tr -d '/+=\n' > docker/secrets/$s; done
#   docker compose -f docker/compose.yaml up -d --build
# Visitors and apps: the balancer, gRPC on :50051, HTTP (and the viewer) on :8080. Map uploads:
# the admin instance, gRPC on 127.0.0.1:50052 (xins-survey --server 127.0.0.1:50052). Redis is
# on the private network only, with a password. More replicas: copy a replica service and add
# it to the balancer's command. tests/integration/deploy_files_test.py checks that the
# services, ports and flags match scripts/fleet.sh.
x-xinsd: &xinsd
  build:
    context: ..
    dockerfile: docker/Dockerfile
    target: runtime
  image: xins:latest
  secrets: [xins_admin_token, xins_redis_password, xins_checkpoint_key]
  networks: [xins]
  restart: unless-stopped
  stop_signal: SIGTERM
  stop_grace_period: 15s
  depends_on:
    redis:
      condition: service_started

services:
  redis:
    image: redis:7.0-bookworm
    command: ["sh", "-c", "exec redis-server --bind 0.0.0.0 --protected-mode yes --requirepass \"$$(cat /run/secrets/xins_redis_password)\" --save '' --appendonly no"]
    secrets: [xins_redis_password]
    networks: [xins]
    restart: unless-stopped

  admin:
    <<: *xinsd
    command: ["--redis", "redis:6379", "--redis-password-file", "/run/secrets/xins_redis_password",
              "--checkpoint-key-file", "/run/secrets/xins_checkpoint_key"]
    ports: ["127.0.0.1:50052:50051", "127.0.0.1:8082:8080"]
    volumes: [admin-data:/var/lib/xins]

  replica-0:
    <<: *xinsd
    command: &replica ["--redis", "redis:6379", "--redis-password-file", "/run/secrets/xins_redis_password",
                       "--checkpoint-key-file", "/run/secrets/xins_checkpoint_key",
                       "--map-source", "admin:50051", "--trusted-proxy", "172.28.0.0/24"]
    volumes: [replica-0-data:/var/lib/xins]
    depends_on: [admin]

  replica-1:
    <<: *xinsd
    command: *replica
    volumes: [replica-1-data:/var/lib/xins]
    depends_on: [admin]

  replica-2:
    <<: *xinsd
    command: *replica
    volumes: [replica-2-data:/var/lib/xins]
    depends_on: [admin]

  balancer:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: balancer
    image: xins-balancer:latest
    command: ["0.0.0.0:50051", "0.0.0.0:8080",
              "replica-0:50051,replica-0:8080", "replica-1:50051,replica-1:8080",
              "replica-2:50051,replica-2:8080"]
    ports: ["50051:50051", "8080:8080"]
    networks: [xins]
    restart: unless-stopped
    depends_on: [replica-0, replica-1, replica-2]

networks:
  xins:
    ipam:
      config:
        - subnet: 172.28.0.0/24

volumes:
  admin-data:
  replica-0-data:
  replica-1-data:
  replica-2-data:

secrets:
  xins_admin_token:
    file: ./secrets/admin-token
  xins_redis_password:
    file: ./secrets/redis-password
  xins_checkpoint_key:
    file: ./secrets/checkpoint-key
