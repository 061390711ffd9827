# The edgegrasp image for cluster runs: Debian 12, the packages of
# scripts/install-deps, the release binary and the suites.
#   docker build -f scripts/cluster/Dockerfile -t edgegrasp .
FROM rust:1.89-bookworm AS build
WORKDIR /src
COPY . .
RUN ./scripts/install-deps && cargo build --release

FROM debian:12
RUN apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libmujoco-dev libosmesa6-dev libegl-dev libegl-mesa0 libgl1-mesa-dri \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/edgegrasp /usr/local/bin/edgegrasp
COPY --from=build /src/scenes /opt/edgegrasp/scenes
WORKDIR /opt/edgegrasp
ENV MUJOCO_GL=egl
ENTRYPOINT ["edgegrasp"]
