# skillgraph service image: multi-stage build, small Debian runtime, non-root user, /data volume.
# Build: docker build -t skillgraph .    Run: docker run -p 8080:8080 -v skillgraph-data:/data skillgraph

# The dependencies build in a layer of their own (cargo-chef): its recipe holds only the
# workspace's manifests and lock file, so a change to the sources alone reuses them.
FROM rust:1-bookworm AS chef
RUN cargo install cargo-chef --version 0.1.78 --locked
WORKDIR /src

FROM chef AS planner
COPY . .
RUN cargo chef prepare --recipe-path recipe.json

FROM chef AS build
COPY --from=planner /src/recipe.json recipe.json
RUN cargo chef cook --release --locked --bin skillgraph --recipe-path recipe.json
COPY . .
RUN cargo build --release --locked --bin skillgraph \
 && strip target/release/skillgraph

FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /app --shell /usr/sbin/nologin skillgraph \
 && mkdir -p /data \
 && chown skillgraph /data
WORKDIR /app
COPY --from=build /src/target/release/skillgraph /usr/local/bin/skillgraph
COPY --from=build /src/skills /app/skills
USER 10001
VOLUME ["/data"]
ENV SKILLGRAPH_LISTEN=0.0.0.0:8080 \
    SKILLGRAPH_DATA_DIR=/data \
    SKILLGRAPH_LIBRARY_DIR=/app/skills \
    SKILLGRAPH_LOG__JSON=true
EXPOSE 8080
# Ready (a model is active) rather than merely alive; the first start trains the graph, so allow
# for that in the start period.
HEALTHCHECK --interval=15s --timeout=3s --start-period=300s --retries=3 \
  CMD ["curl", "-fsS", "http://127.0.0.1:8080/readyz"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["skillgraph"]
CMD ["serve"]
