#!/usr/bin/env bash
# The insertion task (issue 28), what is measured so far: the scripted expert's replay success over
# seeds 0-99 of each task (joint-position sim, no rendering), written to expert_<task>.txt, and three
# expert insertion episodes through the four ROS nodes, scored from their bags (stack_expert.txt);
# the shipped insertion ACT (checkpoints/act_compact_insertion) in-process on seeds 1000-1049
# without noise (rollout_act_compact_insertion_50.txt).
# usage: bash docs/results/insertion/run.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
source <(.venv/bin/python -m acorn.environment)
PAGE=docs/results/insertion
for task in insertion transfer_cube; do
  { echo "\$ python -m acorn.expert.evaluate --task $task --episodes 100"
    /usr/bin/time -f "wall %e s" .venv/bin/python -m acorn.expert.evaluate --task "$task" --episodes 100 2>&1
  } > "$PAGE/expert_$task.txt"
  cat "$PAGE/expert_$task.txt"
done
BAGS=$(mktemp -d)
{ echo "\$ acorn run --task insertion --policy expert --episodes 3 --bag-dir BAGS  (then: acorn score BAGS)"
  /usr/bin/time -f "wall %e s" .venv/bin/acorn run --task insertion --policy expert --episodes 3 --bag-dir "$BAGS" 2>&1 \
    | grep -v "^starting\|logs:"
  .venv/bin/acorn score "$BAGS" 2>&1 | grep -E "^(Metric|SR|ACR |Episodes)"
} > "$PAGE/stack_expert.txt"
rm -rf "$BAGS"
cat "$PAGE/stack_expert.txt"
{ echo "\$ acorn rollout --task insertion --policy checkpoints/act_compact_insertion --episodes 50 --seed 1000"
  /usr/bin/time -f "wall %e s" .venv/bin/acorn rollout --task insertion --policy checkpoints/act_compact_insertion \
    --episodes 50 --seed 1000 2>&1
} > "$PAGE/rollout_act_compact_insertion_50.txt"
cat "$PAGE/rollout_act_compact_insertion_50.txt"
