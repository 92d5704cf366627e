#!/bin/bash
# scripts/carve soak as a user runs it, shortened (CI: 1.5 min; the hour-long run is reported in
# the README): the manager survives a looping bag, windows and resets happen, the JSON is last.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$root/scripts/carve" soak --minutes 1.5 --sample-s 5 --rate 2 > "$out/stdout.txt" 2> "$out/stderr.txt" || {
  tail -n 30 "$out/stderr.txt"; cat "$out/stdout.txt"; exit 1; }
/usr/bin/python3 - "$out/stdout.txt" <<'PY'
import json, sys
r = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
assert r["crashes"] == 0, r
assert r["windows"] >= 5, r
assert r["resets"] >= 2 and r["map_resets"] >= 1, r   # the bag looped and the map followed
assert r["errors_caught"] == 0, r
assert r["map_known_voxels_end"] > 0 and r["rss_mb_end"] > 0, r
print("soak smoke: %(minutes)s min, %(windows)d windows, %(resets)d resets, rss %(rss_mb_start)s -> %(rss_mb_end)s MB" % r)
PY
