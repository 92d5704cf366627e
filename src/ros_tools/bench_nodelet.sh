#!/bin/bash
# scripts/carve bench nodelet: CarveNodelet's latency from image in to outputs out, per window,
# with the ground-truth engine (no network time), as launched by users (bag.launch, the
# OctomapNodelet in the same manager). Runs on a private ROS master so a running system neither
# disturbs the numbers nor sees the bench. The last line printed is one JSON object.
set -euo pipefail

usage() {
  cat <<'USAGE'
usage: scripts/carve bench nodelet [--dataset SPEC | --bag FILE] [--octomap true|false]
                                   [--clouds true|false] [--rate R] [--out FILE.json]
  --dataset SPEC  dataset to make a bag from (default sim:frames=300,width=640,height=480,fps=10)
  --bag FILE      use this bag instead (topics as make-bag writes them, with depth and TF)
  --octomap B     run the OctomapNodelet in the same manager too (default true)
  --clouds B      subscribe to the clouds too (default true; false: the nodelet skips them)
  --rate R        rosbag play rate (default 1.0)
  --out FILE      also write the JSON line here
USAGE
}

dataset="sim:frames=300,width=640,height=480,fps=10"
bag="" octomap=true clouds=true rate=1.0 out=""
while [ $# -gt 0 ]; do
  case $1 in
    --dataset) dataset=$2; shift 2 ;;
    --bag) bag=$2; shift 2 ;;
    --octomap) octomap=$2; shift 2 ;;
    --clouds) clouds=$2; shift 2 ;;
    --rate) rate=$2; shift 2 ;;
    --out) out=$(realpath -m "$2"); shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "bench nodelet: unknown option $1" >&2; usage >&2; exit 2 ;;
  esac
done
for flag in "$octomap" "$clouds"; do
  case $flag in true|false) ;; *) echo "bench nodelet: --octomap and --clouds take true or false" >&2; exit 2 ;; esac
done

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if [ -z "$bag" ]; then
  bag="$work/bench.bag"
  "$(dirname "$0")/carve_make_bag" --dataset "$dataset" --out "$bag" >&2
elif [ ! -s "$bag" ]; then
  echo "bench nodelet: bag $bag does not exist or is empty" >&2
  exit 1
fi

port=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("", 0)); print(s.getsockname()[1])')
export ROS_MASTER_URI="http://localhost:$port"
export ROS_HOME="$work/ros_home"
json="$work/latency.json"
roslaunch --port "$port" carve_ros bench_latency.launch bag:="$(realpath "$bag")" \
  octomap:="$octomap" clouds:="$clouds" rate:="$rate" out:="$json" > "$work/roslaunch.log" 2>&1 || true
if [ ! -s "$json" ]; then
  echo "bench nodelet: the probe reported nothing; roslaunch said:" >&2
  tail -n 40 "$work/roslaunch.log" >&2
  exit 1
fi
grep -A 12 '^carve nodelet latency' "$work/roslaunch.log" | grep -v '^{' || true
[ -n "$out" ] && cp "$json" "$out"
cat "$json"
