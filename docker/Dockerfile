# ACT-ACORN stack on plain Debian + Python 3.11, installed through the very same `make setup`
# that the README and CI use. ROS 2 Jazzy's rclpy and messages come from PyPI wheels.
#   docker build -f docker/Dockerfile -t acorn .
#   docker run --rm -v "$PWD/bags:/opt/acorn/bags" acorn            # the main job
#   docker run --rm acorn make test                                  # the test suite
FROM python:3.11-slim-bookworm

RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends make gcc git \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/acorn
COPY . .
# Installs Debian's GL libraries (we are root here) and the pinned venv.
RUN make setup

CMD ["make", "main"]
