#!/usr/bin/env bash
# usage: [ARM_SEED=7] [ARM_STEPS=1000] train_arm.sh NAME OBJECTIVE [--set ...]; the arms share seed, batches,
# steps, lr, batch size (another ARM_SEED draws another split, batch order, dropout and negatives)
set -euo pipefail
cd /work/main
source <(.venv/bin/python -m acorn.environment)
name=$1; objective=$2; shift 2
exec .venv/bin/acorn train --objective "$objective" --config compact --data data/transfer_cube_50 \
  --init checkpoints/act_compact --out runs/arms/$name --steps ${ARM_STEPS:-1000} --seed ${ARM_SEED:-7} --threads 1 \
  --batch-size 32 --lr 1e-5 --checkpoint-every 250 --val-every 250 --no-progress "$@" > runs/arms/$name.log 2>&1
