#!/usr/bin/python3
"""CarveNodelet re-levels its map live (see relevel_bag.test): a MapCorrection of kind "level"
arrives with every keyframe published so far, the path republished after it carries those poses,
the OctoMap takes it, and the final path's up is within 10 degrees of the true up of the frames
(scripts/carve eval up: the dominant horizontal surfaces of the ground-truth depth)."""
import json
import os
import subprocess
import tempfile
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path

from carve_bag_checks import nodelet_diagnostics, pose_tuple
from carve_ros.msg import MapCorrection

SOURCE_DIR = os.path.abspath(os.path.join(os.path.dirname(os.path.realpath(__file__)), "..", ".."))
MAX_UP_ERROR_DEG = 10.0  # the goal for a 45-frame bag through the nodelet


def up_error_deg(dataset, poses):
    """carve eval up on a TUM file of stamp (ns) -> pose tuple."""
    with tempfile.NamedTemporaryFile("w", suffix=".tum", delete=False) as f:
        for stamp in sorted(poses):
            f.write("%.6f %s\n" % (stamp * 1e-9, " ".join("%.9f" % v for v in poses[stamp])))
        name = f.name
    try:
        out = subprocess.check_output([os.path.join(SOURCE_DIR, "scripts", "carve"), "eval", "up",
                                       "--dataset", dataset, "--est", name,
                                       # make-bag starts the dataset's relative stamps at 1 s
                                       "--stamp-offset", "1"])
    finally:
        os.unlink(name)
    return json.loads(out.decode().strip().splitlines()[-1])


class RelevelBagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.lock = threading.Lock()
        cls.paths = []
        cls.corrections = []
        cls.diag = {}
        rospy.Subscriber("path", Path, cls.on_path, queue_size=100)
        rospy.Subscriber("map_correction", MapCorrection, cls.on_correction, queue_size=100)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=50)
        frames = int(rospy.get_param("~frames"))
        # bag.launch plays the bag; the tail window goes out once the stream is quiet.
        deadline = time.time() + 240
        settled, last = 0, None
        while time.time() < deadline and not rospy.is_shutdown() and settled < 3:
            time.sleep(2.0)
            with cls.lock:
                carve = cls.diag.get("carve", {})
                octo = cls.diag.get("octomap", {})
                now = (carve.get("frames published"), octo.get("clouds inserted"),
                       octo.get("rebuilds"), len(cls.corrections))
                done = (now[0] is not None and int(now[0]) >= frames and
                        octo.get("rebuild running") == "no")
            settled = settled + 1 if done and now == last else 0
            last = now
        time.sleep(2.5)
        with cls.lock:
            rospy.loginfo("CarveNodelet diagnostics: %s", cls.diag.get("carve"))
            rospy.loginfo("octomap diagnostics: %s", cls.diag.get("octomap"))

    @classmethod
    def on_path(cls, msg):
        with cls.lock:
            cls.paths.append({p.header.stamp.to_nsec(): pose_tuple(p.pose) for p in msg.poses})

    @classmethod
    def on_correction(cls, msg):
        with cls.lock:
            cls.corrections.append(msg)

    @classmethod
    def on_diagnostics(cls, msg):
        found = nodelet_diagnostics(msg)
        with cls.lock:
            cls.diag.update(found)

    def levels(self):
        with self.lock:
            return [c for c in self.corrections if c.kind == "level"]

    def test_1_a_level_correction_arrives(self):
        levels = self.levels()
        self.assertGreater(len(levels), 0, "no MapCorrection of kind level arrived")
        with self.lock:
            published = set().union(*self.paths) if self.paths else set()
            carve = dict(self.diag.get("carve", {}))
        for c in levels:
            self.assertEqual(c.header.frame_id, "map")
            self.assertGreater(c.correction_deg, 3.0)  # the threshold
            stamps = [s.to_nsec() for s in c.keyframe_stamps]
            self.assertEqual(len(stamps), len(set(stamps)))
            self.assertEqual(len(c.poses), len(stamps))
            self.assertTrue(set(stamps) <= published, "stamps not published on path")
        self.assertEqual(carve.get("map re-levels"), str(len(levels)))

    def test_2_path_follows_and_the_map_is_level(self):
        levels = self.levels()
        self.assertGreater(len(levels), 0)
        with self.lock:
            paths = list(self.paths)
            octo = dict(self.diag.get("octomap", {}))
        wanted = {s.to_nsec(): pose_tuple(p) for s, p in zip(levels[0].keyframe_stamps,
                                                              levels[0].poses)}
        carrying = [k for k, p in enumerate(paths)
                    if all(s in p and np.allclose(p[s], q, atol=1e-9) for s, q in wanted.items())]
        self.assertTrue(carrying, "no path carries the level correction's poses")
        # The OctoMap re-posed its keyframes (a rebuild in the background).
        self.assertGreater(int(octo.get("rebuilds", "0")), 0, "the OctoMap was not re-posed")
        dataset = rospy.get_param("~dataset")
        # As first published (the last path before the correction) and at the end.
        final = up_error_deg(dataset, paths[-1])
        before = paths[carrying[0] - 1] if carrying[0] > 0 else {}
        first = up_error_deg(dataset, before) if len(before) >= 3 else None
        rospy.loginfo("map up: %s deg off the true up before the re-level, %.2f deg at the end "
                      "(%d poses)", "%.2f" % first["error_deg"] if first else "?",
                      final["error_deg"], final["pairs"])
        self.assertGreaterEqual(final["pairs"], 40)
        self.assertLessEqual(final["error_deg"], MAX_UP_ERROR_DEG)
        if first:
            self.assertLess(final["error_deg"], first["error_deg"])


if __name__ == "__main__":
    rospy.init_node("relevel_bag_test")
    rostest.rosrun("carve_ros", "relevel_bag", RelevelBagTest)
