#!/bin/bash
# Runs one rostest file (ctest calls this with the workspace environment already sourced).
# A test declares the inputs it needs as <arg name="..."/>; they are made (once, cached in
# $CARVE_TEST_BAG_DIR) or found here and passed in.
set -eu
test_file=$1
args=()
declares() { grep -q "<arg name=\"$1\"/>" "$test_file"; }
bag_dir=${CARVE_TEST_BAG_DIR:-${ROS_HOME:-/tmp}/test_bags}
mkdir -p "$bag_dir"
make_bag() {  # make_bag FILE DATASET_SPEC [make-bag flags...]: once, atomically
  local out=$1 dataset=$2
  shift 2
  if [ ! -s "$out" ]; then
    "$(dirname "$0")/../../scripts/carve" make-bag --dataset "$dataset" "$@" --out "$out.tmp" &&
      mv "$out.tmp" "$out"
  fi
}
# <arg name="bag"/>: a bag of the built-in scene.
sim="$bag_dir/sim_40f_320x240.bag"
if declares bag; then
  make_bag "$sim" "sim:frames=40,width=320,height=240,fps=10"
  args+=("bag:=$sim")
fi
# <arg name="fault_bag"/>: the same bag with a covered lens (frames 12-23 black, depth invalid),
# depth stamped 3 ms after colour, and TF withheld for frames 30-32 (make_fault_bag.py).
if declares fault_bag; then
  fault="$bag_dir/sim_40f_320x240_faults.bag"
  make_bag "$sim" "sim:frames=40,width=320,height=240,fps=10"
  if [ ! -s "$fault" ]; then
    /usr/bin/python3 "$(dirname "$0")/make_fault_bag.py" "$sim" "$fault.tmp" --dark 12:24 \
      --depth-offset-ms 3 --tf-gap 30:33 && mv "$fault.tmp" "$fault"
  fi
  args+=("fault_bag:=$fault")
fi
# <arg name="camera_bag"/>: a real camera's inputs from the built-in scene: plumb_bob distortion,
# walking slowly (0.2 m/s: the orbit's centripetal acceleration tilts the mean accelerometer
# reading by ~0.25 deg), tilted 15 deg and rolled 5 deg, JPEG colour, CameraInfo with D, depth
# with its own CameraInfo, an IMU at 200 Hz on /camera/imu; <arg name="pinhole_bag"/>: the same
# path, raw, undistorted.
camera_sim="sim:frames=40,width=320,height=240,fps=10,speed=0.2,tilt_deg=15,roll_deg=5"
if declares camera_bag; then
  make_bag "$bag_dir/sim_camera_distorted.bag" "$camera_sim,distortion=plumb_bob" --imu --compressed
  args+=("camera_bag:=$bag_dir/sim_camera_distorted.bag")
fi
if declares pinhole_bag; then
  make_bag "$bag_dir/sim_camera_pinhole.bag" "$camera_sim"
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
real_bag="$shared/data/7scenes_redkitchen_30f_320x240.bag"
if declares shared_bag; then
  require_shared "$real_bag"
  args+=("shared_bag:=$real_bag")
fi
# <arg name="compressed_shared_bag"/>: that bag with JPEG colour (make-bag's JPEG option) under
# /cam_c/..., camera frame camera_c_optical, ground truth camera_gt_c: played beside the raw one.
if declares compressed_shared_bag; then
  require_shared "$real_bag"
  compressed="$bag_dir/7scenes_redkitchen_30f_320x240_jpeg.bag"
  make_bag "$compressed" "bag:$real_bag" --compressed \
    --image-topic /cam_c/rgb/image_raw --info-topic /cam_c/rgb/camera_info \
    --depth-topic /cam_c/depth/image_raw --camera-frame camera_c_optical --gt-frame camera_gt_c
  args+=("compressed_shared_bag:=$compressed")
fi
# <arg name="level_bag"/> + <arg name="level_dataset"/>: 45 frames of the 7-Scenes loop data
# (sequence frames 600-688, no other test uses them) as a bag, and the dataset spec of the same
# frames for the test's ground truth. CARVE_LEVEL_FRAMES=A:B picks other frames of the loop data
# (A:A+45; sequence frames 2A to 2A+88), to check a cut from anywhere by hand.
if declares level_bag; then
  level_data="$shared/data/7scenes_redkitchen_loop"
  require_shared "$level_data/frame-000688.pose.txt"
  level_frames=${CARVE_LEVEL_FRAMES:-300:345}
  level_dataset="7scenes:$level_data,frames=$level_frames"
  level_bag="$bag_dir/7scenes_loop_frames_${level_frames/:/_}.bag"
  make_bag "$level_bag" "$level_dataset"
  args+=("level_bag:=$level_bag" "level_dataset:=$level_dataset")
fi
if declares tiny_dir; then
  tiny="$shared/fixtures/vggt_tiny"
  require_shared "$tiny/weights.safetensors"
  args+=("tiny_dir:=$tiny")
fi
exec rostest "$test_file" "${args[@]}"
