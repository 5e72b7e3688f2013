#!/usr/bin/env bash
# The same benchmarks at an earlier commit and at HEAD, alternately, in one sitting (so a slower or
# faster machine moves both): acorn bench stack twice each (3 compact-ACT lockstep episodes, a
# process per node and composed, against the bare loop), then an 80-episode 2-worker composed sweep
# each. Usage: tools/ab_before_after.sh REV OUT_DIR (from the repository root, after make setup, on
# a quiet machine). Writes OUT_DIR/ab_{stack1,stack2,sweep}_{before,after}.txt. About 8 minutes.
set -uo pipefail
rev=${1:?usage: tools/ab_before_after.sh REV OUT_DIR}
out=$(realpath -m "${2:?usage: tools/ab_before_after.sh REV OUT_DIR}")
mkdir -p "$out"
root=$(pwd)
old=$(mktemp -d)/before
git worktree add -q --detach "$old" "$rev"
trap 'git worktree remove --force "$old"' EXIT
run_at() {  # LABEL TREE NAME CMD...
  local label=$1 tree=$2 name=$3; shift 3
  ( cd "$tree" && export PYTHONPATH="$tree/src:$tree/ros_ws/src/acorn_ros" \
    && eval "$("$root/.venv/bin/python" -m acorn.environment)" && echo "\$ (at $label) $*" && "$@" ) \
    > "$out/ab_${name}_${label}.txt" 2>&1
}
for round in 1 2; do
  for label in before after; do
    tree=$old; [ "$label" = after ] && tree=$root
    run_at "$label" "$tree" "stack$round" "$root/.venv/bin/acorn" bench stack --policy "$root/checkpoints/act_compact" \
      --episodes 3 --seed 1000 --realtime-steps 0
    grep "ratio to bare" "$out/ab_stack${round}_$label.txt"
  done
done
for label in before after; do
  tree=$old; [ "$label" = after ] && tree=$root
  sweep=$(mktemp -d)
  run_at "$label" "$tree" sweep "$root/.venv/bin/acorn" eval --policy "act=$root/checkpoints/act_compact" --noise normal \
    --episodes 80 --seed 1000 --workers 2 --out "$sweep/out" --no-plots --composed
  grep "throughput" "$out/ab_sweep_$label.txt"
  rm -rf "$sweep"
done
