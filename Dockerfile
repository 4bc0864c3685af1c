# skillgraph service image: multi-stage build, small Debian runtime, non-root user, /data volume.
# Build: docker build -t skillgraph .    Run: docker run -p 8080:8080 -v skillgraph-data:/data skillgraph

FROM rust:1-bookworm AS build
WORKDIR /src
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
USER skillgraph
VOLUME ["/data"]
ENV SKILLGRAPH_LISTEN=0.0.0.0:8080 \
    SKILLGRAPH_DATA_DIR=/data \
    SKILLGRAPH_LIBRARY_DIR=/app/skills \
    SKILLGRAPH_LOG__JSON=true
EXPOSE 8080
# Ready (a model is active) rather than merely alive; the first start trains the graph, so allow
# for that in the start period.
HEALTHCHECK --interval=15s --timeout=3s --start-period=300s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/readyz || exit 1
STOPSIGNAL SIGTERM
ENTRYPOINT ["skillgraph"]
CMD ["serve"]
