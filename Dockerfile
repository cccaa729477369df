# syntax=docker/dockerfile:1
# Multi-stage build: a full Rust toolchain builds the binary; the runtime image holds only the
# binary, CA certificates and curl for the health check, and runs as an unprivileged user.

FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
# Dependencies first, so source edits don't rebuild them.
COPY Cargo.toml Cargo.lock ./
COPY gp/Cargo.toml gp/Cargo.toml
COPY store/Cargo.toml store/Cargo.toml
COPY core/Cargo.toml core/Cargo.toml
COPY http/Cargo.toml http/Cargo.toml
COPY plot/Cargo.toml plot/Cargo.toml
COPY lab/Cargo.toml lab/Cargo.toml
# Stub sources of every crate (and the benches gp declares) build the dependencies alone.
RUN for c in gp store core http plot lab; do mkdir -p $c/src && echo '' > $c/src/lib.rs; done \
 && mkdir -p src gp/benches && echo 'fn main() {}' > src/main.rs && echo '' > src/lib.rs \
 && for b in objective model fit_timing suggest; do echo 'fn main() {}' > gp/benches/$b.rs; done \
 && cargo build --release --locked --bin mtgp || true
COPY . .
RUN touch src/main.rs src/lib.rs */src/lib.rs \
 && cargo build --release --locked --bin mtgp \
 && strip target/release/mtgp

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin mtgp \
 && mkdir -p /data && chown mtgp:mtgp /data
COPY --from=build /src/target/release/mtgp /usr/local/bin/mtgp
USER mtgp
WORKDIR /data
VOLUME ["/data"]
# Listening on every interface needs authentication (serve refuses `off` there): changes need a
# `write` token, reads stay open. Create one in the running container (the CLI opens the same
# database through MTGP_DATABASE_URL):  docker exec <container> mtgp token create --scope write
# Set MTGP_AUTH=required to put reads behind a `read` token too.
ENV MTGP_ADDR=0.0.0.0:8080 \
    MTGP_DATABASE_URL=sqlite:///data/mtgp.db \
    MTGP_AUTH=writes \
    RUST_LOG=info
EXPOSE 8080
HEALTHCHECK --interval=15s --timeout=3s --start-period=10s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["mtgp"]
CMD ["serve", "--log-format", "json"]
