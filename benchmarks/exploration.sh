#!/usr/bin/env bash
# Naive vs constrained exploration, the shape of the paper's Figs. 5 and 6: tours from vertex 0,
# 5000 episodes (100 epochs of 50), one run per budget and exploration, then one PNG per area.
#   bash benchmarks/exploration.sh [OUT_DIR] [EPISODES]
set -euo pipefail
out=${1:-results/exploration}
episodes=${2:-5000}
run() {  # world budget planner
  local dir="$out/$1/$3-B$2"
  if [ -f "$dir/plan.json" ]; then echo "have $dir"; return; fi
  robot-ipp plan --world "$1" --start 0 --end 0 --budget "$2" --planner "$3" --episodes "$episodes" --quiet --out "$dir/plan.json" \
    | head -1
}
for b in 30 35 40 45 50; do for p in rl rl-naive; do run area_one "$b" "$p"; done; done
for b in 100 110 120 130 140; do for p in rl rl-naive; do run area_two "$b" "$p"; done; done
for w in area_one area_two; do
  robot-ipp curves "$out/$w"/rl-naive-B* --out "$out/$w-naive.png"
  robot-ipp curves "$out/$w"/rl-B* --out "$out/$w-constrained.png"
done
