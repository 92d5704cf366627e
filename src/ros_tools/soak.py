#!/usr/bin/python3
"""scripts/carve soak: plays a looping bag through both nodelets (bag.launch, ground-truth engine,
OctomapNodelet) for N minutes on a private ROS master, and samples the nodelet manager's RSS, the
map size and the pipeline's counters. Progress goes to stderr; the last line printed is one JSON
object: rss_mb_start, rss_mb_end, rss_growth_per_hour_mb (least squares over the samples after
the warm-up), rss_growth_percent_per_hour, windows, resets, crashes, ...
  scripts/carve soak [--minutes N] [--bag FILE] [--rate R] [--sample-s S] [--warmup-min W]"""
import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time


def free_port():
    s = socket.socket()
    s.bind(("", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def rss_mb(pid):
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def slope_per_hour(samples):
    """Least-squares slope of (t_s, value) in value per hour."""
    if len(samples) < 2:
        return 0.0
    n = len(samples)
    mt = sum(t for t, _ in samples) / n
    mv = sum(v for _, v in samples) / n
    den = sum((t - mt) ** 2 for t, _ in samples)
    if den == 0:
        return 0.0
    return sum((t - mt) * (v - mv) for t, v in samples) / den * 3600.0


def parent_pid(pid):
    try:
        with open("/proc/%d/stat" % pid) as f:
            # pid (comm) state ppid ...: comm may hold spaces, so split after its ")".
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def descends_from(pid, ancestor):
    while pid and pid > 1:
        if pid == ancestor:
            return True
        pid = parent_pid(pid)
    return False


def find_manager(launch_pid, timeout_s):
    """Our roslaunch's nodelet manager: another one on the machine (a second soak, a bench run)
    matches the same name, so only a descendant of launch_pid counts."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        out = subprocess.run(["pgrep", "-f", "__name:=carve_manager"], capture_output=True, text=True)
        pids = [int(p) for p in out.stdout.split() if descends_from(int(p), launch_pid)]
        if pids:
            return pids[0]
        time.sleep(0.5)
    return None


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--bag", help="bag to loop (default: the built-in scene, 100 frames 640x480)")
    parser.add_argument("--rate", type=float, default=1.0)
    parser.add_argument("--sample-s", type=float, default=10.0)
    parser.add_argument("--warmup-min", type=float, default=5.0,
                        help="RSS growth is fitted after this (at most a third of the run)")
    args = parser.parse_args()
    if args.minutes <= 0 or args.sample_s <= 0:
        parser.error("--minutes and --sample-s must be > 0")

    here = os.path.dirname(os.path.abspath(__file__))  # the link in devel/lib/carve_ros
    work = tempfile.mkdtemp(prefix="carve_soak_")
    bag = args.bag
    if not bag:
        bag = os.path.join(work, "soak.bag")
        subprocess.run([os.path.join(here, "carve_make_bag"), "--dataset",
                        "sim:frames=100,width=640,height=480,fps=10", "--out", bag],
                       check=True, stdout=sys.stderr)
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://localhost:%d" % port, ROS_HOME=os.path.join(work, "ros_home"))
    os.environ.update(env)
    log = open(os.path.join(work, "roslaunch.log"), "w")
    launch = subprocess.Popen(["roslaunch", "--port", str(port), "carve_ros", "bag.launch",
                               "bag:=" + os.path.realpath(bag), "engine:=groundtruth", "loop:=true",
                               "rate:=%g" % args.rate, "scale_mode:=metric_depth"],
                              stdout=log, stderr=subprocess.STDOUT, env=env)
    status = {}
    lock = threading.Lock()
    try:
        pid = find_manager(launch.pid, 60)
        if pid is None:
            raise SystemExit("soak: the nodelet manager did not start; see " + log.name)
        import rospy
        from diagnostic_msgs.msg import DiagnosticArray

        def on_diagnostics(msg):
            for s in msg.status:
                key = "carve" if "pipeline" in s.name else "octomap" if s.name.lstrip("/").startswith("octomap") else None
                if key:
                    with lock:
                        status[key] = {kv.key: kv.value for kv in s.values}

        rospy.init_node("carve_soak_probe", anonymous=True, disable_signals=True)
        rospy.Subscriber("/diagnostics", DiagnosticArray, on_diagnostics, queue_size=20)
        start = time.time()
        end = start + args.minutes * 60.0
        warmup_s = min(args.warmup_min * 60.0, args.minutes * 60.0 / 3.0)
        samples, crashes = [], 0
        while time.time() < end:
            rss = rss_mb(pid)
            if rss is None:
                crashes = 1
                print("soak: the nodelet manager (pid %d) is gone" % pid, file=sys.stderr)
                break
            t = time.time() - start
            with lock:
                carve, octo = dict(status.get("carve", {})), dict(status.get("octomap", {}))
            samples.append((t, rss, int(carve.get("windows", 0)), int(octo.get("known voxels", 0))))
            print("soak %6.1f min: rss %.1f MB, windows %s, resets %s, map %s voxels, store %s MB" % (
                t / 60.0, rss, carve.get("windows", "?"), carve.get("resets", "?"),
                octo.get("known voxels", "?"), octo.get("keyframe store (MB)", "?")), file=sys.stderr)
            time.sleep(min(args.sample_s, max(0.0, end - time.time())))
        with lock:
            carve, octo = dict(status.get("carve", {})), dict(status.get("octomap", {}))
        after = [(t, r) for t, r, _, _ in samples if t >= warmup_s]
        growth = slope_per_hour(after)
        rss_after = after[0][1] if after else (samples[0][1] if samples else 0.0)
        result = {
            "minutes": round((samples[-1][0] if samples else 0.0) / 60.0, 2),
            "rss_mb_start": round(samples[0][1], 1) if samples else None,
            "rss_mb_after_warmup": round(rss_after, 1),
            "rss_mb_end": round(samples[-1][1], 1) if samples else None,
            "rss_mb_max": round(max(r for _, r, _, _ in samples), 1) if samples else None,
            "rss_growth_per_hour_mb": round(growth, 2),
            "rss_growth_percent_per_hour": round(100.0 * growth / rss_after, 2) if rss_after else None,
            "windows": int(carve.get("windows", 0)),
            "windows_rejected": int(carve.get("windows rejected", 0)),
            "frames_published": int(carve.get("frames published", 0)),
            "resets": int(carve.get("resets", 0)),
            "map_resets": int(octo.get("resets", 0)),
            "map_known_voxels_end": int(octo.get("known voxels", 0)),
            "keyframe_store_mb_end": float(octo.get("keyframe store (MB)", 0.0)),
            "errors_caught": int(carve.get("errors caught", 0)) + int(octo.get("errors caught", 0)),
            "crashes": crashes,
        }
        print(json.dumps(result))
        return 1 if crashes else 0
    finally:
        launch.terminate()
        try:
            launch.wait(timeout=20)
        except subprocess.TimeoutExpired:
            launch.kill()
        log.close()


if __name__ == "__main__":
    sys.exit(main())
