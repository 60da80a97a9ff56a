# docker compose -f docker/compose.yaml up   (from the repository root)
# Put the admin token in docker/admin-token first: head -c 32 /dev/urandom | base64 > docker/admin-token
services:
  xinsd:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "50051:50051"
      - "8080:8080"
    volumes:
      - xins-data:/var/lib/xins
    secrets:
      - xins_admin_token
    restart: unless-stopped
    stop_signal: SIGTERM
    stop_grace_period: 15s
volumes:
  xins-data:
secrets:
  xins_admin_token:
    file: ./admin-token
