#!/bin/bash
# Loop closure as a user runs it (scripts/carve offline --loop-closure on|off), ground-truth engine
# with drift (issue #12's corruption):
#  - the built-in orbit run 1.5 turns: loops on the second turn, every accepted loop true (the two
#    frames within 0.5 m and 30 degrees of viewing direction in the ground truth), ATE <= 0.5x;
#  - a straight line through the built-in room: no loop;
#  - ../shared's 500-frame 7-Scenes loop, seeds 1-3 (the issue's proof): every loop true, ATE at
#    most 0.5x and <= 4 cm on each seed (the figures are in README "Loop closure");
#  - ../shared's 300-frame 7-Scenes set (no revisit): no loop.
# With CI=true a missing ../shared fails; elsewhere it is skipped (exit 77) saying so.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
carve="$root/scripts/carve"
corrupt() { echo "depth=0.02,trans=0.01,rot=0.5,fov=0.03,drift_rot=0.5,drift_scale=0.02,seed=$1"; }
shared="${CARVE_SHARED_DIR:-$root/../shared}"

run() {  # name dataset on|off [seed, default 1]
  "$carve" offline --dataset "$2" --corrupt "$(corrupt "${4:-1}")" --loop-closure "$3" --no-depth \
    --no-map --quiet --out "$out/$1" > "$out/$1.txt"
}
run orbit_on "sim:frames=300,width=320,height=240,fps=10,path=orbit" on
run orbit_off "sim:frames=300,width=320,height=240,fps=10,path=orbit" off
run line "sim:frames=200,width=320,height=240,path=line" on
have_shared=1
for d in 7scenes_redkitchen_loop 7scenes_redkitchen; do
  if [ ! -d "$shared/data/$d" ]; then
    [ "${CI:-}" = true ] && { echo "FAIL: $shared/data/$d is absent and CI=true always has ../shared"; exit 1; }
    have_shared=0
  fi
done
if [ $have_shared = 1 ]; then
  for seed in 1 2 3; do
    run "kitchen_loop_on$seed" "7scenes:$shared/data/7scenes_redkitchen_loop" on "$seed"
    run "kitchen_loop_off$seed" "7scenes:$shared/data/7scenes_redkitchen_loop" off "$seed"
  done
  run kitchen "7scenes:$shared/data/7scenes_redkitchen" on
fi
/usr/bin/python3 "$root/test/tools/loop_closure_check.py" "$out" $have_shared
grep -q "loops        : [0-9]* accepted" "$out/orbit_on.txt" || { echo "FAIL: no loop summary line"; exit 1; }
if [ $have_shared = 0 ]; then
  echo "SKIPPED: the 7-Scenes parts ($shared/data is absent; set CARVE_SHARED_DIR)"
  exit 77
fi
