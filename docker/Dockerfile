# magcald container image (Debian 12).
#
# Build from the repository root (the build context must be the whole tree):
#   docker build -f docker/Dockerfile -t magcald .        or   docker compose -f docker/compose.yaml up
#
# Stage 1 ("build") runs exactly the scripts the README uses — scripts/deps, then scripts/build
# with the same flags as scripts/run — so what the test suite exercises is what the image runs.
# Stage 3 is debian:12 with the runtime libraries only, a non-root user and the database on a
# volume. tests/integration/docker_files_test.cpp checks this file against the tree (there is no
# Docker engine on the development machines), so renaming a script or folder fails a test.

FROM debian:12 AS build
WORKDIR /src
# Dependencies first: this layer is cached until the scripts change.
COPY scripts/ scripts/
RUN scripts/deps && rm -rf /var/lib/apt/lists/*
COPY CMakeLists.txt ./
COPY fit/ fit/
COPY export/ export/
COPY storage/ storage/
COPY wire/ wire/
COPY auth/ auth/
COPY api/ api/
COPY server/ server/
COPY cli/ cli/
# The same configuration scripts/run builds (tests and benchmarks off). To run the suite inside the
# build instead, use scripts/test (it also needs tests/ and bench/ copied in).
RUN scripts/build Release -DMAGCAL_BUILD_TESTS=OFF -DMAGCAL_BUILD_BENCH=OFF \
 && strip build/release/server/magcald

# Stage 2 ("web"): the dashboard, built by the same web/build.sh that scripts/run uses (it
# installs Debian's nodejs + npm when missing, and sources scripts/lib/npm_ci.sh). The runtime
# stage needs only its output.
FROM debian:12 AS web
WORKDIR /src
COPY scripts/lib/npm_ci.sh scripts/lib/npm_ci.sh
COPY web/ web/
RUN web/build.sh && rm -rf /var/lib/apt/lists/*

FROM debian:12 AS runtime
# Runtime libraries of the build stage's -dev packages: cpp-httplib 0.11 (pulls libssl3, zlib1g,
# libbrotli1), SQLite, libpq (the PostgreSQL client library; no server); curl for the
# HEALTHCHECK. Nothing else.
RUN apt-get update \
 && apt-get install -y --no-install-recommends libcpp-httplib0.11 libsqlite3-0 libpq5 libssl3 curl \
 && rm -rf /var/lib/apt/lists/*
# A system user without a shell owns the database folder; the server never runs as root.
RUN useradd --system --uid 10001 --user-group --home-dir /var/lib/magcald --shell /usr/sbin/nologin magcald \
 && mkdir -p /var/lib/magcald \
 && chown magcald:magcald /var/lib/magcald
COPY --from=build /src/build/release/server/magcald /usr/local/bin/magcald
COPY --from=web /src/web/dist /usr/share/magcald/web
# The binary's compiled-in dashboard path is the build tree's; point it at the copy.
ENV MAGCAL_WEB_ROOT=/usr/share/magcald/web
# The SQLite file (and its -wal/-shm) live here; declared after the chown so ownership sticks.
VOLUME /var/lib/magcald
EXPOSE 8080
USER magcald
WORKDIR /var/lib/magcald
# /healthz answers while the process is alive; start-period covers the database quick_check.
HEALTHCHECK --interval=30s --timeout=3s --start-period=15s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
# SIGTERM is the graceful shutdown (finish in-flight requests, close the database).
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/magcald"]
# A non-loopback listen address needs tokens (--tokens FILE or MAGCAL_TOKENS), or an explicit
# --insecure-open: without either this default refuses to start and says so. Pass tokens, e.g.
#   docker run -e MAGCAL_TOKENS="write:$(openssl rand -hex 16)" -p 127.0.0.1:8080:8080 magcald
# docker/compose.yaml publishes the port on the host's loopback only and passes --insecure-open.
CMD ["--listen", "0.0.0.0:8080", "--db", "/var/lib/magcald/magcald.db"]
