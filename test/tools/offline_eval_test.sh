#!/bin/bash
# End-to-end check of the tools as a user runs them: scripts/carve offline on a small built-in
# scene, then scripts/carve eval on its files must reproduce report.json; make-bag's output must
# play (rosbag info) with the expected topics and message counts, and its camera options
# (--compressed, --imu, distortion in camera_info) read back right (make_bag_check.py).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
carve="$root/scripts/carve"

"$carve" offline --dataset "sim:frames=24,width=160,height=120" --engine groundtruth \
  --corrupt "depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=2" --window 8 --overlap 2 \
  --resolution 0.1 --quiet --out "$out/run" > "$out/summary.txt"
for f in trajectory.tum groundtruth.tum intrinsics.json cloud.ply map.bt report.json overview.png; do
  [ -s "$out/run/$f" ] || { echo "FAIL: offline did not write $f"; exit 1; }
done
depth_pngs=$(ls "$out/run/depth" | wc -l)
[ "$depth_pngs" = 24 ] || { echo "FAIL: $depth_pngs depth PNGs, expected 24"; exit 1; }

"$carve" eval ate --gt "$out/run/groundtruth.tum" --est "$out/run/trajectory.tum" > "$out/ate.json"
"$carve" eval depth --gt "$out/run/gt_depth" --pred "$out/run/depth" --align sequence > "$out/depth.json"
"$carve" eval fov --gt "$out/run/intrinsics_gt.json" --pred "$out/run/intrinsics.json" > "$out/fov.json"
/usr/bin/python3 - "$out" <<'PY'
import json, sys
out = sys.argv[1]
report = json.load(open(out + "/run/report.json"))
ate = json.load(open(out + "/ate.json"))
depth = json.load(open(out + "/depth.json"))
fov = json.load(open(out + "/fov.json"))
assert report["frames"] == 24 and report["outputs"] == 24, report
assert ate["pairs"] == report["ate"]["pairs"] == 24, (ate, report["ate"])
assert abs(ate["rmse"] - report["ate"]["rmse"]) < 1e-6, (ate, report["ate"])
assert ate["rmse"] < 0.05, ate                  # 1 cm / 0.5 deg pose noise, 2 % depth noise
assert depth["frames"] == 24 and depth["abs_rel"] < 0.05, depth
assert 0.01 < fov["fov_rel"] < 0.05, fov        # the injected 3 % FoV error
print("offline + eval agree: ATE %.4f m, AbsRel %.4f, FoV rel %.4f" % (ate["rmse"], depth["abs_rel"], fov["fov_rel"]))
PY

"$carve" make-bag --dataset "sim:frames=10,width=80,height=60" --out "$out/sim.bag" 2> "$out/make_bag.log"
info=$(rosbag info "$out/sim.bag")
for topic in "/camera/rgb/image_raw *10 msgs" "/camera/rgb/camera_info *10 msgs" "/camera/depth/image_raw *10 msgs" "/tf *10 msgs"; do
  echo "$info" | grep -Eq "$topic" || { echo "FAIL: rosbag info lacks '$topic'"; echo "$info"; exit 1; }
done
echo "make-bag output plays: $(echo "$info" | grep -c msgs) topics"
# Compressed colour, camera_info with D (colour and depth), the synthetic IMU, read back.
mkdir -p "$out/camera"
/usr/bin/python3 "$root/test/tools/make_bag_check.py" "$carve" "$out/camera"
echo "1 passed, 0 failed"
