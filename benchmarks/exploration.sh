#!/usr/bin/env bash
# Naive vs constrained exploration, the shape of the paper's Figs. 5 and 6: tours from vertex 0,
# 5000 episodes (100 epochs of 50), one run per budget and exploration, then two PNGs per area.
# Learning curves of the v1 search (no climb, which would end them at 60 %; one basin imitated;
# no Go-Explore), as the README's figures were drawn.
#   bash benchmarks/exploration.sh area_one|area_two [OUT_DIR] [EPISODES]
# Finished runs are kept and skipped. Two areas in parallel on 2 cores: set OMP_NUM_THREADS=1.
set -euo pipefail
world=$1
out=${2:-results/exploration}
episodes=${3:-5000}
case $world in
  area_one) budgets="30 35 40 45 50" ;;
  area_two) budgets="100 110 120 130 140" ;;
  *) echo "usage: $0 area_one|area_two [OUT_DIR] [EPISODES]" >&2; exit 2 ;;
esac
for b in $budgets; do
  for p in rl rl-naive; do
    dir="$out/$world/$p-B$b"
    if [ -f "$dir/plan.json" ]; then echo "have $dir"; continue; fi
    robot-ipp plan --world "$world" --start 0 --end 0 --budget "$b" --planner "$p" --episodes "$episodes" --quiet \
      --polish-share 0 --imitate-elites 1 --go-explore 0 --out "$dir/plan.json" | head -1
  done
done
robot-ipp curves "$out/$world"/rl-naive-B* --out "$out/$world-naive.png"
robot-ipp curves "$out/$world"/rl-B* --out "$out/$world-constrained.png"
