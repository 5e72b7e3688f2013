#!/usr/bin/env bash
# Insertion (issue 28), the trained policies: the ACT-ACORN fine-tune of the shipped insertion ACT
# (the transfer cube's protocol: the paper's literal ACORN objective, 1000 steps of batch 32 at lr
# 1e-5, seed 7, one thread) and its control, the same fine-tune with ACT's own objective (L1 + KL);
# all three without noise in-process (seeds 1000-1049), and all three through the ROS stack at LIGHT,
# NORMAL and HEAVY (100 episodes per level, seeds 1000-1099, the same seeds and noise draws for each,
# recording on, AM-J / AM-E against the insertion references).
# Writes training_acorn/, training_act_finetune/, rollout_*_50.txt and sweep_100ep/ here, and
# checkpoints/acorn_compact_insertion (the control stays in runs/insertion/act_ft: not shipped).
# Resumable: a finished step is not redone (the sweep resumes from its bags).
# usage: bash docs/results/insertion/sweep.sh   (from the repository root; about 60 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/../../.."
source <(.venv/bin/python -m acorn.environment)
PAGE=docs/results/insertion
RUN=runs/insertion/acorn
[ -d data/insertion_50 ] || .venv/bin/acorn collect --task insertion --episodes 50 --out data/insertion_50
[ -f checkpoints/references_insertion.safetensors ] || \
  .venv/bin/acorn references data/insertion_50 --out checkpoints/references_insertion.safetensors
if [ ! -f "$RUN/final/config.json" ]; then
  /usr/bin/time -o runs/insertion/acorn.time -f "acorn_insertion wall %e s, cpu %U s" .venv/bin/acorn train \
    --objective acorn --config compact --data data/insertion_50 --init checkpoints/act_compact_insertion \
    --out "$RUN" --steps 1000 --seed 7 --threads 1 --batch-size 32 --lr 1e-5 --checkpoint-every 250 \
    --val-every 250 --no-progress > runs/insertion/acorn_train.log 2>&1
fi
[ -f checkpoints/acorn_compact_insertion/config.json ] || cp -r "$RUN/final" checkpoints/acorn_compact_insertion
CONTROL=runs/insertion/act_ft
if [ ! -f "$CONTROL/final/config.json" ]; then
  /usr/bin/time -o runs/insertion/act_ft.time -f "act_finetune_insertion wall %e s, cpu %U s" .venv/bin/acorn train \
    --objective act --config compact --data data/insertion_50 --init checkpoints/act_compact_insertion \
    --out "$CONTROL" --steps 1000 --seed 7 --threads 1 --batch-size 32 --lr 1e-5 --checkpoint-every 250 \
    --val-every 250 --no-progress > runs/insertion/act_ft_train.log 2>&1
fi
mkdir -p "$PAGE/training_act_finetune"
cp "$CONTROL/train_log.csv" "$CONTROL/run.json" "$CONTROL"/*.png runs/insertion/act_ft.time "$PAGE/training_act_finetune/" 2>/dev/null || true
mkdir -p "$PAGE/training_acorn"
cp "$RUN/train_log.csv" "$RUN/run.json" "$RUN"/*.png runs/insertion/acorn.time "$PAGE/training_acorn/" 2>/dev/null || true
for name in act_compact_insertion acorn_compact_insertion; do
  out="$PAGE/rollout_${name}_50.txt"
  [ -f "$out" ] && continue
  { echo "\$ acorn rollout --task insertion --policy checkpoints/$name --episodes 50 --seed 1000"
    /usr/bin/time -f "wall %e s" .venv/bin/acorn rollout --task insertion --policy "checkpoints/$name" \
      --episodes 50 --seed 1000 2>&1
  } > "$out"
done
out="$PAGE/rollout_act_finetune_insertion_50.txt"
[ -f "$out" ] || { echo "\$ acorn rollout --task insertion --policy $CONTROL/final --episodes 50 --seed 1000"
  /usr/bin/time -f "wall %e s" .venv/bin/acorn rollout --task insertion --policy "$CONTROL/final" \
    --episodes 50 --seed 1000 2>&1; } > "$out"
.venv/bin/acorn eval --task insertion --policy act=checkpoints/act_compact_insertion \
  --policy acorn=checkpoints/acorn_compact_insertion --policy act_ft="$CONTROL/final" \
  --noise light normal heavy --episodes 100 --seed 1000 \
  --workers 2 --composed --references checkpoints/references_insertion.safetensors --out runs/insertion/sweep
# report/: the sweep's report (rebuilt, with nothing left to run, by the command run again);
# report_as_run/: the one it wrote while it ran (its wall time and throughput).
mkdir -p "$PAGE/sweep_100ep" && rm -rf "$PAGE/sweep_100ep/report"
cp -r runs/insertion/sweep/report "$PAGE/sweep_100ep/report"
tail -n 3 "$PAGE"/rollout_*_50.txt
