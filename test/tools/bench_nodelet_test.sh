#!/bin/bash
# scripts/carve bench nodelet as a user runs it, on a small built-in scene: the probe must see
# windows whose latency parts add up (no timing is asserted: that is the benchmark's job).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$root/scripts/carve" bench nodelet --dataset "sim:frames=100,width=320,height=240,fps=10" \
  --out "$out/latency.json" > "$out/stdout.txt" 2>&1 || { cat "$out/stdout.txt"; exit 1; }
tail -n 1 "$out/stdout.txt" | cmp - "$out/latency.json" || { echo "FAIL: last line is not the JSON"; exit 1; }
/usr/bin/python3 - "$out/latency.json" <<'PY'
import json, math, sys
r = json.load(open(sys.argv[1]))
assert r["windows"] >= 2, r                       # 100 frames, keyframes gated, windows of 8
assert r["rejected"] == 0 and r["unmatched"] == 0, r
assert 90 < r["frame_period_ms"] < 110, r         # played at 10 Hz
for key in ("latency_ms_p50", "depth_latency_ms_p50", "points_latency_ms_p50", "non_network_ms_p50"):
    assert math.isfinite(r[key]) and r[key] > 0, (key, r)
# All outputs are out only after the stages the window message reports.
assert r["latency_ms_p50"] >= r["alignment_ms_p50"] + r["output_ms_p50"], r
assert r["latency_ms_p50"] >= max(r["window_latency_ms_p50"], r["depth_latency_ms_p50"]), r
print("bench nodelet: %d windows, latency p50 %.1f ms (%.1f ms without inference)"
      % (r["windows"], r["latency_ms_p50"], r["non_network_ms_p50"]))
PY
