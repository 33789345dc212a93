# docker compose -f docker/compose.replicas.yaml up --build
#
# Scaling out (README "Scaling out"): PostgreSQL 15, two stateless magcald replicas sharing it,
# nginx in front (docker/nginx/templates: TLS, least_conn) on https://127.0.0.1:8443.
# Before the first start, next to this file:
#   tls/fullchain.pem, tls/privkey.pem     the certificate nginx serves
#   postgres-password                      the database password (one line)
#   pgpass                                 postgres:5432:magcald:magcald:<the same password>
#   tokens                                 magcald's bearer tokens (role:token lines, docs/cli.md)
# Move an existing SQLite database over first with
#   magcald migrate --from magcald.db --to postgresql://magcald:PASSWORD@HOST:5432/magcald
# More replicas: raise deploy.replicas (PostgreSQL's default max_connections of 100 covers five
# replicas at --db-pool 16 plus their LISTEN connections).
services:
  postgres:
    image: postgres:15
    environment:
      POSTGRES_USER: magcald
      POSTGRES_DB: magcald
      POSTGRES_PASSWORD_FILE: /run/secrets/postgres-password
    secrets: [postgres-password]
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "magcald", "-d", "magcald"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  # Stateless: each replica keeps only a cache that PostgreSQL's NOTIFY keeps coherent. They
  # create / migrate the schema themselves (once, under an advisory lock).
  magcald-replica:
    image: magcald:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
    deploy:
      replicas: 2
    # The URI carries no password: libpq reads it from PGPASSFILE.
    command: ["--listen", "0.0.0.0:8080",
              "--db", "postgresql://magcald@postgres:5432/magcald", "--db-pool", "16",
              "--tokens", "/run/secrets/tokens"]
    environment:
      PGPASSFILE: /run/secrets/pgpass
    secrets:
      - source: pgpass
        mode: 0400
        uid: "10001"
      - source: tokens
        mode: 0400
        uid: "10001"
    depends_on:
      postgres:
        condition: service_healthy
    # Ready = PostgreSQL answers and the schema is checked (503 while it does not); nginx starts
    # once the replicas are healthy, and the orchestrator restarts one that stays unhealthy.
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/readyz"]
      interval: 5s
      timeout: 3s
      retries: 3
      start_period: 10s
    restart: unless-stopped
    # Graceful shutdown finishes in-flight uploads (see compose.yaml).
    stop_grace_period: 20s

  nginx:
    image: nginx:1.22
    ports:
      - "127.0.0.1:8443:443"
    environment:
      # One name for all replicas: nginx resolves it to every replica's address at start-up.
      MAGCALD_UPSTREAM: magcald-replica:8080
      NGINX_HTTPS_LISTEN: "443"
      NGINX_HTTP_LISTEN: "80"
      NGINX_SERVER_NAME: localhost
      TLS_CERT: /etc/nginx/tls/fullchain.pem
      TLS_KEY: /etc/nginx/tls/privkey.pem
    volumes:
      - ./nginx/templates:/etc/nginx/templates:ro
      - ./tls:/etc/nginx/tls:ro
    depends_on:
      magcald-replica:
        condition: service_healthy
    restart: unless-stopped

secrets:
  postgres-password:
    file: ./postgres-password
  pgpass:
    file: ./pgpass
  tokens:
    file: ./tokens

volumes:
  postgres-data:
