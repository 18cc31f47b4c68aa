# Image for predrecon-server (Debian 12, the project's own package list).
# Build from the repository root: docker build -f deploy/Dockerfile -t predrecon .
FROM debian:bookworm AS build
WORKDIR /src
COPY . .
RUN bash scripts/install_deps.sh && make build

FROM debian:bookworm
RUN apt-get update && apt-get install -y --no-install-recommends \
      libgrpc++1.51 libprotobuf32 libopenblas0-pthread && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/bin/predrecon-server /src/build/bin/predrecon-probe /usr/local/bin/
EXPOSE 50051
USER nobody
ENTRYPOINT ["/usr/local/bin/predrecon-server"]
CMD ["--listen=0.0.0.0:50051", "--services=spm,planner"]
