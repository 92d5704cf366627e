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
# Tests that declare <arg name="shared_bag"/> or <arg name="tiny_dir"/> need ../shared (CI has
# it): they run on its real-data bag / the parity fixture's network, or skip saying what is absent.
shared=${CARVE_SHARED_DIR:-$(cd "$(dirname "$0")/../../.." && pwd)/shared}
require_shared() {
  if [ ! -f "$1" ]; then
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
