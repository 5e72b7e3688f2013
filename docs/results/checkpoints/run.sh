#!/usr/bin/env bash
# The gradient probes of docs/results/checkpoints/README.md (issue 26): how often the ACORN hinge is
# on and how its gradient compares with Huber's, on 256 held-out chunks (the validation split of the
# fine-tune's seed 7), at the start of each shipped ACT-ACORN fine-tune, part-way and at the end.
# The probed runs live on the machine that trained them (runs/seeds/A_s7, runs/insertion/acorn);
# the shipped start and end are checkpoints/. Then the page: make_page.py.
# usage: bash docs/results/checkpoints/run.sh   (from the repository root; about 2 minutes)
set -euo pipefail
cd "$(dirname "$0")/../../.."
source <(.venv/bin/python -m acorn.environment)
PAGE=docs/results/checkpoints
.venv/bin/python -m acorn.policy.probes --policy start=checkpoints/act_compact \
  --policy step750=runs/seeds/A_s7/checkpoints/step_00000750 --policy step1000=checkpoints/acorn_compact \
  --data data/transfer_cube_50 --seed 7 --samples 256 --json "$PAGE/probe_acorn_compact.json" > /dev/null
.venv/bin/python -m acorn.policy.probes --policy start=checkpoints/act_compact_insertion \
  --policy step1000=checkpoints/acorn_compact_insertion \
  --data data/insertion_50 --seed 7 --samples 256 --json "$PAGE/probe_acorn_compact_insertion.json" > /dev/null
.venv/bin/python "$PAGE/make_page.py"
