# docker compose -f docker/compose.yaml up --build
#   one magcald on a SQLite file: the default, and enough for a studio. Several replicas on
#   PostgreSQL behind nginx: docker/compose.replicas.yaml (README "Scaling out").
# The build context is the repository root (the Dockerfile runs scripts/deps and scripts/build).
services:
  magcald:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: magcald:latest
    # Published on the host's loopback only (put a TLS reverse proxy, and tokens, in front for a
    # network). Inside the container magcald must listen on 0.0.0.0 for the published port to
    # reach it, which without tokens it refuses unless told --insecure-open.
    command: ["--listen", "0.0.0.0:8080", "--db", "/var/lib/magcald/magcald.db", "--insecure-open"]
    ports:
      - "127.0.0.1:8080:8080"
    volumes:
      - magcald-data:/var/lib/magcald
    restart: unless-stopped
    # Graceful shutdown: requests in flight get magcald's --drain-seconds (10 s) for their I/O,
    # running handlers finish, then the database closes; give the whole stop more than that.
    stop_grace_period: 20s
volumes:
  magcald-data:
