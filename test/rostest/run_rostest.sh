#!/bin/bash
# Runs one rostest file (ctest calls this with the workspace environment already sourced).
# A test that declares <arg name="bag"/> gets a bag of the built-in scene, made here first.
set -eu
test_file=$1
args=()
if grep -q '<arg name="bag"/>' "$test_file"; then
  bag_dir=${CARVE_TEST_BAG_DIR:-${ROS_HOME:-/tmp}/test_bags}
  mkdir -p "$bag_dir"
  bag="$bag_dir/sim_40f_320x240.bag"
  if [ ! -s "$bag" ]; then
    "$(dirname "$0")/../../scripts/carve" make-bag --dataset "sim:frames=40,width=320,height=240,fps=10" \
      --out "$bag.tmp" && mv "$bag.tmp" "$bag"
  fi
  args+=("bag:=$bag")
fi
# <arg name="fault_bag"/>: the same bag with a covered lens (frames 12-23 black, depth invalid),
# depth stamped 3 ms after colour, and TF withheld for frames 30-32 (make_fault_bag.py).
if grep -q '<arg name="fault_bag"/>' "$test_file"; then
  bag_dir=${CARVE_TEST_BAG_DIR:-${ROS_HOME:-/tmp}/test_bags}
  sim="$bag_dir/sim_40f_320x240.bag"
  fault="$bag_dir/sim_40f_320x240_faults.bag"
  if [ ! -s "$sim" ]; then
    "$(dirname "$0")/../../scripts/carve" make-bag --dataset "sim:frames=40,width=320,height=240,fps=10" \
      --out "$sim.tmp" && mv "$sim.tmp" "$sim"
  fi
  if [ ! -s "$fault" ]; then
    /usr/bin/python3 "$(dirname "$0")/make_fault_bag.py" "$sim" "$fault.tmp" --dark 12:24 \
      --depth-offset-ms 3 --tf-gap 30:33 && mv "$fault.tmp" "$fault"
  fi
  args+=("fault_bag:=$fault")
fi
# Tests that declare <arg name="shared_bag"/> or <arg name="tiny_dir"/> need ../shared (CI has
# it): they run on its real-data bag / the parity fixture's network, or skip saying what is absent
# (with CI=true they fail instead: a skipped proof is no proof).
shared=${CARVE_SHARED_DIR:-$(cd "$(dirname "$0")/../../.." && pwd)/shared}
require_shared() {
  if [ ! -f "$1" ]; then
    if [ "${CI:-}" = true ]; then
      echo "FAILED: $1 is absent, and CI always has ../shared"
      exit 1
    fi
    echo "SKIPPED: $1 is absent (set CARVE_SHARED_DIR to the shared folder to run this)"
    exit 0
  fi
}
if grep -q '<arg name="shared_bag"/>' "$test_file"; then
  real_bag="$shared/data/7scenes_redkitchen_30f_320x240.bag"
  require_shared "$real_bag"
  args+=("shared_bag:=$real_bag")
fi
if grep -q '<arg name="tiny_dir"/>' "$test_file"; then
  tiny="$shared/fixtures/vggt_tiny"
  require_shared "$tiny/weights.safetensors"
  args+=("tiny_dir:=$tiny")
fi
exec rostest "$test_file" "${args[@]}"
