#!/usr/bin/env bash
# The latency study of issue 29: success and missed steps against an added one-way latency between
# the policy's host and the robot's (two network namespaces, a delaying relay; root only). Writes
# latency.md, latency.json and latency.png here and the whole output to bench_latency.txt.
# usage: bash docs/results/latency/run.sh   (about 20 minutes on this 2-core machine; keep it quiet)
set -euo pipefail
cd "$(dirname "$0")/../../.."
source <(.venv/bin/python -m acorn.environment)
/usr/bin/time -f "wall %e s" .venv/bin/acorn bench latency --policy checkpoints/act_compact --noise normal \
  --episodes 20 --seed 1000 --latencies 0 25 50 100 200 --out docs/results/latency 2>&1 | tee docs/results/latency/bench_latency.txt
