#!/usr/bin/env bash
# The collapse control (issue 26): every arm at the setting where the literal reading collapsed
# (800 steps from checkpoints/act_compact, the compact preset's batch 8 and lr 1e-4), and the
# literal reading with its lr changed alone; A again with seed 8. Two fine-tunes at a
# time, one thread each, then 50 no-noise episodes in-process per fine-tune (seeds 2000-2049).
# usage: bash docs/results/collapse_control/run.sh   (from the repository root; ~1 h on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/../../.."
source <(.venv/bin/python -m acorn.environment)
OUT=runs/collapse
mkdir -p "$OUT"
[ -d data/transfer_cube_50 ] || .venv/bin/acorn collect --episodes 50 --out data/transfer_cube_50
train() {  # NAME SEED OBJECTIVE [extra args]
  local name=$1 seed=$2 objective=$3; shift 3
  [ -f "$OUT/$name/final/config.json" ] && return 0
  /usr/bin/time -f "$name wall %e s, cpu %U s" .venv/bin/acorn train --objective "$objective" --config compact \
    --data data/transfer_cube_50 --init checkpoints/act_compact --out "$OUT/$name" --steps 800 --seed "$seed" \
    --threads 1 --checkpoint-every 800 --val-every 400 --no-progress "$@" > "$OUT/$name.log" 2>&1
  tail -1 "$OUT/$name.log"
}
train A_s7 7 acorn &                                                       # literal: batch 8, lr 1e-4
train C_s7 7 act; wait                                                     # ACT's L1 + KL
train B_s7 7 acorn --set use_contrastive=false &                           # Huber + KL
train E_s7 7 acorn --set contrastive_average=elements; wait                # the shipped reading
train A_lr1e-5_s7 7 acorn --lr 1e-5 &                                      # literal, lr changed only
train A_s8 8 acorn; wait                                                   # literal, a second seed
train A_b32_s7 7 acorn --batch-size 32                                     # literal, batch changed only
# Not run (batch 32 is 4x the CPU of batch 8; the arms above kept the start's success with one seed):
#   train C_s8 8 act                                                       # ACT's L1 + KL, a second seed
for run in "$OUT"/*/final; do
  name=$(basename "$(dirname "$run")")
  [ -f "$OUT/$name.nonoise.txt" ] && continue
  .venv/bin/acorn rollout --policy "$run" --episodes 50 --seed 2000 --noise none > "$OUT/$name.nonoise.txt" 2>&1
  echo "$name: $(grep -i 'success' "$OUT/$name.nonoise.txt" | tail -1)"
done
