# syntax=docker/dockerfile:1
# The rumbo image: the five service binaries (and the `rumbo` command line) on a slim
# Debian, run as an unprivileged user. Build from the repository's root:
#   docker build -f deploy/compose/Dockerfile -t rumbo:0.1.0 .
# Every service runs from this one image: `command:` picks the binary.

# --- build: release binaries (the workspace needs no protoc: protox compiles the proto)
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked \
        -p rumbo-planner -p rumbo-trajectory -p rumbo-controller -p rumbo-gateway \
        -p rumbo-simulator -p rumbo-cli \
 && install -d /out \
 && install -m 0755 \
        target/release/rumbo-planner target/release/rumbo-trajectory \
        target/release/rumbo-controller target/release/rumbo-gateway \
        target/release/rumbo-simulator target/release/rumbo \
        /out/

# --- run: glibc of the same Debian release, no compiler, no shell tools beyond the base
FROM debian:bookworm-slim AS run
RUN groupadd --system --gid 65532 rumbo \
 && useradd --system --uid 65532 --gid 65532 --home-dir /nonexistent --no-create-home \
        --shell /usr/sbin/nologin rumbo \
 && install -d -o 65532 -g 65532 -m 0750 /var/lib/rumbo /var/lib/rumbo/maps
COPY --from=build /out/ /usr/local/bin/
USER 65532:65532
# Stored maps (planner.data_dir); mount a volume here to keep them.
VOLUME ["/var/lib/rumbo/maps"]
EXPOSE 50051 50052 50053 50054 50055
# A bad configuration exits 64; SIGTERM drains and exits 0.
STOPSIGNAL SIGTERM
CMD ["/usr/local/bin/rumbo-planner", "--help"]
