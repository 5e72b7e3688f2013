#!/usr/bin/env bash
# The stock-vs-fast-path equality test run N times in a row (issue 27's stress run): each run
# starts both stacks afresh. Usage: tools/stress_equality.sh [N] (default 10), from the repository
# root after make setup; prints one line per run and the count that passed; exit 1 if any failed.
set -uo pipefail
n=${1:-10}
python=${PYTHON:-.venv/bin/python}
eval "$(PYTHONPATH=src${PYTHONPATH:+:$PYTHONPATH} "$python" -m acorn.environment)"
passed=0
for i in $(seq 1 "$n"); do
  start=$(date +%s)
  if "$python" -m pytest -q -p no:cacheprovider -m slow --basetemp "/tmp/stress_equality_$i" tests/ros/test_executor_equality.py > "/tmp/stress_equality_$i.log" 2>&1; then
    passed=$((passed + 1)); verdict=passed
  else
    verdict="FAILED (log /tmp/stress_equality_$i.log)"
  fi
  echo "run $i/$n: $verdict in $(( $(date +%s) - start )) s"
done
echo "$passed/$n passed"
[ "$passed" -eq "$n" ]
