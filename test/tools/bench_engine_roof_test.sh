#!/bin/bash
# carve_bench_engine's GEMM roof (issue #14) as a user runs it, on the tiny fixture's config (no
# weights needed: --perturb): with --roof N the JSON carries the roof and the engine's fraction of
# it; --roof 0 skips it (nulls). Usage: bench_engine_roof_test.sh [path/to/carve_bench_engine];
# without one it looks in the catkin devel space. 77: the fixture is absent (outside CI).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
bin=${1:-$root/build/ws/devel/lib/carve_ros/carve_bench_engine}
config=""
for dir in "${CARVE_SHARED_DIR:-}" "$root/shared" "$root/../shared"; do
  if [[ -n $dir && -f $dir/fixtures/vggt_tiny/config.json ]]; then
    config=$dir/fixtures/vggt_tiny/config.json
    break
  fi
done
if [[ -z $config ]]; then
  echo "SKIPPED: fixtures/vggt_tiny/config.json is absent"
  [[ ${CI:-} == true ]] && exit 1
  exit 77
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# Small shapes: 1 frame 224x224 and a 512 roof keep each run at a few seconds on 2 cores.
common=(--config "$config" --frames 1 --size 224x224 --perturb --threads 2 --warmup 0 --repeats 1)
for run in "fp32 512" "fp32 0" "bf16 512"; do
  read -r dtype roof <<< "$run"
  OMP_WAIT_POLICY=PASSIVE "$bin" "${common[@]}" --dtype "$dtype" --roof "$roof" \
    > "$out/$dtype-$roof.json" 2> "$out/$dtype-$roof.log" || { cat "$out/$dtype-$roof.log"; exit 1; }
done
/usr/bin/python3 - "$out" <<'PY'
import json, os, sys
def last_json(name):
    return json.loads(open(os.path.join(sys.argv[1], name)).read().strip().splitlines()[-1])
def check_roof(name, dtype, gemms):
    r = last_json(name + ".json")
    assert r["dtype"] == dtype and r["roof_n"] == 512 and r["roof_gemm"] in gemms, r
    assert r["roof_gflops"] > 0 and r["roof_ms"] > 0 and r["roof_cpu_ms"] > 0, r
    assert r["achieved_gflops"] > 0 and r["roof_fraction"] > 0 and r["roof_cpu_fraction"] > 0, r
    assert abs(r["roof_fraction"] - r["achieved_gflops"] / r["roof_gflops"]) < 1e-9, r
    log = open(os.path.join(sys.argv[1], name + ".log")).read()
    assert "GEMM roof (512x512 %s, %s" % (r["roof_gemm"], dtype) in log, log
    return r
# The engine's oneDNN GEMMs where this LibTorch exports them (sgemm, bf16bf16f32), else at::mm.
r = check_roof("fp32-512", "fp32", ("dnnl_sgemm", "at::mm"))
b = check_roof("bf16-512", "bf16", ("dnnl_gemm_bf16bf16f32", "at::mm"))
s = last_json("fp32-0.json")
assert s["roof_n"] == 0, s
for key in ("roof_gemm", "roof_gflops", "roof_ms", "roof_cpu_ms", "roof_fraction",
            "roof_cpu_fraction"):
    assert s[key] is None, (key, s)
assert "GEMM roof" not in open(os.path.join(sys.argv[1], "fp32-0.log")).read()
print("bench engine roof (512^3): fp32 %s %.1f GFLOP/s, fraction %.2f; bf16 %s %.1f GFLOP/s, "
      "fraction %.2f" % (r["roof_gemm"], r["roof_gflops"], r["roof_fraction"], b["roof_gemm"],
                         b["roof_gflops"], b["roof_fraction"]))
PY
