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
# <arg name="camera_bag"/>: a real camera's inputs from the built-in scene: plumb_bob distortion,
# walking slowly (0.2 m/s: the orbit's centripetal acceleration tilts the mean accelerometer
# reading by ~0.25 deg), tilted 15 deg and rolled 5 deg, JPEG colour, CameraInfo with D, depth with its own CameraInfo,
# an IMU at 200 Hz on /camera/imu; <arg name="pinhole_bag"/>: the same path, raw, undistorted.
camera_sim="frames=40,width=320,height=240,fps=10,speed=0.2,tilt_deg=15,roll_deg=5"
make_sim_bag() {  # make_sim_bag FILE OPTIONS [make-bag flags...]
  local out=$1 options=$2
  shift 2
  if [ ! -s "$out" ]; then
    "$(dirname "$0")/../../scripts/carve" make-bag --dataset "sim:$options" "$@" --out "$out.tmp" &&
      mv "$out.tmp" "$out"
  fi
}
if grep -q '<arg name="camera_bag"/>' "$test_file"; then
  bag_dir=${CARVE_TEST_BAG_DIR:-${ROS_HOME:-/tmp}/test_bags}
  mkdir -p "$bag_dir"
  make_sim_bag "$bag_dir/sim_camera_distorted.bag" "$camera_sim,distortion=plumb_bob" --imu --compressed
  args+=("camera_bag:=$bag_dir/sim_camera_distorted.bag")
fi
if grep -q '<arg name="pinhole_bag"/>' "$test_file"; then
  make_sim_bag "$bag_dir/sim_camera_pinhole.bag" "$camera_sim"
  args+=("pinhole_bag:=$bag_dir/sim_camera_pinhole.bag")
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
# <arg name="compressed_shared_bag"/>: that bag with JPEG colour (make-bag --compressed) under
# /cam_c/..., camera frame camera_c_optical, ground truth camera_gt_c: played beside the raw one.
if grep -q '<arg name="compressed_shared_bag"/>' "$test_file"; then
  bag_dir=${CARVE_TEST_BAG_DIR:-${ROS_HOME:-/tmp}/test_bags}
  mkdir -p "$bag_dir"
  compressed="$bag_dir/7scenes_redkitchen_30f_320x240_jpeg.bag"
  if [ ! -s "$compressed" ]; then
    "$(dirname "$0")/../../scripts/carve" make-bag --dataset "bag:$real_bag" --compressed \
      --image-topic /cam_c/rgb/image_raw --info-topic /cam_c/rgb/camera_info \
      --depth-topic /cam_c/depth/image_raw --camera-frame camera_c_optical --gt-frame camera_gt_c \
      --out "$compressed.tmp" && mv "$compressed.tmp" "$compressed"
  fi
  args+=("compressed_shared_bag:=$compressed")
fi
if grep -q '<arg name="tiny_dir"/>' "$test_file"; then
  tiny="$shared/fixtures/vggt_tiny"
  require_shared "$tiny/weights.safetensors"
  args+=("tiny_dir:=$tiny")
fi
exec rostest "$test_file" "${args[@]}"
