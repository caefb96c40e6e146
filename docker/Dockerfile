# bleedsim-server image. Build from the repository root:
#   docker build -f docker/Dockerfile -t bleedsim .

# Build stage: install the toolchain and libraries, build, run every test, install.
FROM debian:bookworm AS build
WORKDIR /src
COPY scripts/deps scripts/packages.txt /src/scripts/
RUN ./scripts/deps && rm -rf /var/lib/apt/lists/*
COPY . /src
RUN ./scripts/deps && ./scripts/test && cmake --install build/release --prefix /opt/bleedsim

# Runtime stage: only the shared libraries the programs load, and curl for the health check.
FROM debian:bookworm-slim
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libtbb12 libassimp5 libprotobuf32 libopenvdb10.0 libmeshoptimizer2d curl ca-certificates \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /opt/bleedsim /opt/bleedsim
RUN useradd --system --user-group --uid 10001 --home-dir /data --shell /usr/sbin/nologin bleedsim \
 && mkdir -p /data && chown bleedsim:bleedsim /data
USER bleedsim
EXPOSE 8080
VOLUME /data
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["/opt/bleedsim/bin/bleedsim-server", "--host", "0.0.0.0", "--data-dir", "/data"]
