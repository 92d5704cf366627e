"""Checks the offline runs of loop_closure_test.sh: loops true against the ground truth, ATE."""
import json
import math
import sys


def poses(path):
    """TUM file -> {stamp as written: (position, viewing direction)}."""
    out = {}
    for line in open(path):
        if line.startswith("#") or not line.strip():
            continue
        v = line.split()
        x, y, z, w = (float(c) for c in v[4:8])
        view = (2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y))  # R[:, 2]
        out[v[0]] = ([float(c) for c in v[1:4]], view)
    return out


def check_loops(run):
    report = json.load(open(f"{run}/report.json"))
    gt = poses(f"{run}/groundtruth.tum")
    written = poses(f"{run}/trajectory.tum")
    for loop in report["loops"]:
        a, b = ("%.6f" % loop["stamp_a"], "%.6f" % loop["stamp_b"])
        assert a in written and b in written, f"{run}: loop stamps {a} {b} not in trajectory.tum"
        (pa, va), (pb, vb) = gt[a], gt[b]
        dist = math.dist(pa, pb)
        angle = math.degrees(math.acos(max(-1.0, min(1.0, sum(p * q for p, q in zip(va, vb))))))
        assert dist <= 0.5 and angle <= 30, f"{run}: false loop {a} - {b}: {dist:.2f} m, {angle:.1f} deg"
        assert loop["correction_m"] >= 0 and loop["correction_deg"] >= 0, loop
    return report


def main():
    out, have_shared = sys.argv[1], sys.argv[2] == "1"
    on, off = check_loops(f"{out}/orbit_on"), json.load(open(f"{out}/orbit_off/report.json"))
    assert on["loop_closure"] and not off["loop_closure"] and not off["loops"], (on, off)
    first_lap = 190  # keyframes: the orbit closes its first turn at ~keyframe 190 (fps 10, 0.5 m/s)
    assert len(on["loops"]) >= 3, f"orbit: {len(on['loops'])} loops"
    assert all(l["keyframe_b"] >= first_lap - 10 for l in on["loops"]), on["loops"]
    ratio = on["ate"]["rmse"] / off["ate"]["rmse"]
    assert ratio <= 0.5, f"orbit: ATE {on['ate']['rmse']:.4f} with, {off['ate']['rmse']:.4f} without"
    print(f"orbit: {len(on['loops'])} loops, ATE {on['ate']['rmse']*100:.2f} cm vs {off['ate']['rmse']*100:.2f} cm ({ratio:.2f}x)")
    line = check_loops(f"{out}/line")
    assert not line["loops"], f"line: {len(line['loops'])} loops on a path that never returns"
    print(f"line: 0 loops ({len(line['loops_rejected'])} rejected)")
    if not have_shared:
        return
    # Issue #12's goal on every seed: ATE with loop closure <= 0.5x without and <= 4 cm.
    loop_reports = {}
    for seed in (1, 2, 3):
        on = loop_reports[seed] = check_loops(f"{out}/kitchen_loop_on{seed}")
        off = json.load(open(f"{out}/kitchen_loop_off{seed}/report.json"))
        ratio = on["ate"]["rmse"] / off["ate"]["rmse"]
        assert len(on["loops"]) >= 3, f"7-Scenes loop seed {seed}: {len(on['loops'])} loops"
        assert on["ate"]["rmse"] <= 0.04 and ratio <= 0.5, (seed, on["ate"], off["ate"])
        print(f"7-Scenes loop seed {seed}: {len(on['loops'])} loops, ATE {on['ate']['rmse']*100:.2f} cm "
              f"vs {off['ate']['rmse']*100:.2f} cm ({ratio:.3f}x)")
    on = loop_reports[1]
    # Re-levelling (issue #12): the first window's up is far off; from keyframe 100 on the map's up
    # is within 5 degrees of the ground truth's dominant horizontal surfaces.
    up = on["map_up"]
    assert up["relevels"] and up["error_deg_max_from_keyframe_100"] <= 5.0, up
    assert up["error_deg_final"] < up["error_deg_first"], up
    print(f"7-Scenes loop: map up {up['error_deg_first']:.1f} deg off at first, "
          f"{up['error_deg_max_from_keyframe_100']:.1f} at most from keyframe 100 on")
    kitchen = check_loops(f"{out}/kitchen")
    assert not kitchen["loops"], f"7-Scenes 300 frames: {len(kitchen['loops'])} loops, it never returns"
    print("7-Scenes 300 frames: 0 loops")


main()
