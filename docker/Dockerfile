# ACT-ACORN stack on plain Debian + Python 3.11, installed through the very same `make setup`
# that the README and CI use. ROS 2 Jazzy's rclpy and messages come from PyPI wheels.
#   docker build -f docker/Dockerfile -t acorn .
#   docker run --rm --shm-size=512m -v "$PWD/bags:/opt/acorn/bags" acorn   # the main job
#   docker run --rm --shm-size=512m acorn make test                         # the test suite
#   docker run --rm --shm-size=512m acorn acorn run --policy expert          # any acorn command
# --shm-size: the Fast DDS profile's 64 MiB shared-memory segment does not fit Docker's default
# 64 MB /dev/shm.
FROM python:3.11-slim-bookworm

RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends make gcc git \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/acorn
COPY . .
# Installs Debian's GL libraries (we are root here) and the pinned venv.
RUN make setup
# The venv first on PATH, so `acorn ...` as the container command and the node scripts find it.
ENV PATH=/opt/acorn/.venv/bin:$PATH

CMD ["make", "main"]
