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
COPY --from=build /src/models/spm.weights /usr/local/share/predrecon/models/spm.weights
# LibTorch's OpenMP threads spin at barriers by default, which costs the SPM
# an order of magnitude on a shared CPU (docs/spm.md).
ENV OMP_WAIT_POLICY=PASSIVE
EXPOSE 50051
USER nobody
ENTRYPOINT ["/usr/local/bin/predrecon-server"]
CMD ["--listen=0.0.0.0:50051", "--services=spm,planner", "--spm_weights=/usr/local/share/predrecon/models/spm.weights"]
