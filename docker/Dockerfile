# Saltus daemon image. Build from the repository root:
#   docker build -f docker/Dockerfile -t saltus .
# Both stages install from scripts/packages.txt (the one package list; a test checks it).

FROM debian:bookworm AS build
COPY scripts/packages.txt /tmp/packages.txt
RUN apt-get update \
 && apt-get install -y --no-install-recommends $(awk '!/^#/ && NF && $2 ~ /(^|,)build(,|$)/ {print $1}' /tmp/packages.txt) \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
# The same configure and build as scripts/test.sh (warnings are errors), without the tests.
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSALTUS_WERROR=ON \
          -DSALTUS_BUILD_TESTS=OFF -DSALTUS_BUILD_BENCH=OFF \
 && cmake --build /build -j "$(nproc)" \
 && cmake --install /build --prefix /opt/saltus

FROM debian:bookworm-slim AS runtime
COPY scripts/packages.txt /tmp/packages.txt
RUN apt-get update \
 && apt-get install -y --no-install-recommends $(awk '!/^#/ && NF && $2 ~ /(^|,)runtime(,|$)/ {print $1}' /tmp/packages.txt) \
 && rm -rf /var/lib/apt/lists/* /tmp/packages.txt \
 && useradd --system --create-home --uid 10001 saltus \
 && mkdir -p /data && chown saltus:saltus /data
COPY --from=build /opt/saltus/bin/saltus /usr/local/bin/saltus
USER saltus
VOLUME ["/data"]
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["saltus", "serve", "--host", "0.0.0.0", "--port", "8080", "--data", "/data"]
