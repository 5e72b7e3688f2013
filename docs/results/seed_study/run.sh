#!/usr/bin/env bash
# The seed study (issue 26): three independent fine-tunes (seeds 7, 8, 9; the same data, the same
# start checkpoints/act_compact, 1000 steps of batch 32 at lr 1e-5, the protocol of
# acorn_measurement/train_arm.sh) of each of three arms:
#   A  ACORN, the paper's literal reading (hinge averaged over steps)
#   C  ACT's own objective, L1 + 10 KL (the baseline of the same budget)
#   E  ACORN with the hinge averaged over steps x joints as Huber is (the reading shipped as acorn_compact_elements)
# Two fine-tunes at a time, one thread each; after each pair, both are evaluated through the ROS
# stack at LIGHT, NORMAL and HEAVY (100 episodes per level, seeds 1000-1099: the same seeds and
# noise draws for every fine-tune), 50 no-noise episodes in-process (seeds 2000-2049), and the
# per-episode terms are copied to docs/results/seed_study/episodes/ (what the analysis reads).
# Resumable: a fine-tune, evaluation or copy that is already there is not redone.
# usage: bash docs/results/seed_study/run.sh [NAME ...]   (default: all nine, in pairs as listed)
set -euo pipefail
cd "$(dirname "$0")/../../.."
source <(.venv/bin/python -m acorn.environment)
OUT=runs/seeds
PAGE=docs/results/seed_study
mkdir -p "$OUT" "$PAGE/episodes" "$PAGE/train"
[ -d data/transfer_cube_50 ] || .venv/bin/acorn collect --episodes 50 --out data/transfer_cube_50

train() {  # NAME (arm letter, _s, seed)
  local name=$1 arm=${1%%_s*} seed=${1##*_s} objective=(acorn)
  case $arm in
    A) ;;
    C) objective=(act) ;;
    E) objective=(acorn --set contrastive_average=elements) ;;
    *) echo "unknown arm in $name (A, C or E)" >&2; return 2 ;;
  esac
  [ -f "$OUT/$name/final/config.json" ] && return 0
  /usr/bin/time -o "$OUT/$name.time" -f "$name wall %e s, cpu %U s" .venv/bin/acorn train \
    --objective "${objective[@]:0:1}" --config compact --data data/transfer_cube_50 \
    --init checkpoints/act_compact --out "$OUT/$name" --steps 1000 --seed "$seed" --threads 1 \
    --batch-size 32 --lr 1e-5 --checkpoint-every 250 --val-every 250 --no-progress \
    "${objective[@]:1}" > "$OUT/$name.log" 2>&1
  cat "$OUT/$name.time"
}

evaluate() {  # NAME
  local name=$1
  mkdir -p "$PAGE/train/$name"
  cp "$OUT/$name/train_log.csv" "$OUT/$name/run.json" "$OUT/$name.time" "$PAGE/train/$name/" 2>/dev/null || true
  if [ ! -f "$PAGE/episodes/$name.nonoise.txt" ]; then
    .venv/bin/acorn rollout --policy "$OUT/$name/final" --episodes 50 --seed 2000 --noise none \
      > "$PAGE/episodes/$name.nonoise.txt" 2>&1
  fi
  if [ ! -f "$PAGE/episodes/$name.csv" ]; then
    [ -f "$OUT/eval/$name/report/scores.json" ] || .venv/bin/acorn eval --policy "$name=$OUT/$name/final" \
      --noise light normal heavy --episodes 100 --seed 1000 --workers 2 --composed \
      --references checkpoints/references.safetensors --out "$OUT/eval/$name"
    .venv/bin/acorn score "$OUT/eval/$name/bags" --references checkpoints/references.safetensors \
      --episodes-csv "$PAGE/episodes/$name.csv" > /dev/null
  fi
  echo "$name: $(tail -1 "$PAGE/episodes/$name.nonoise.txt")"
}

names=("$@")
[ ${#names[@]} -gt 0 ] || names=(A_s7 C_s7 E_s7 A_s8 C_s8 E_s8 A_s9 C_s9 E_s9)
for ((i = 0; i < ${#names[@]}; i += 2)); do
  pair=("${names[@]:i:2}")
  pids=()
  for name in "${pair[@]}"; do train "$name" & pids+=($!); done
  for pid in "${pids[@]}"; do wait "$pid"; done   # a failed fine-tune stops the study
  for name in "${pair[@]}"; do evaluate "$name"; done
done
