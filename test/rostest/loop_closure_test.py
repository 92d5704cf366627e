#!/usr/bin/python3
"""CarveNodelet closes loops live on a bag of the built-in scene's orbit (see loop_closure.test):
a MapCorrection (kind loop) arrives, the path republished after it carries the corrected poses and
is closer to the ground truth than the poses as first published, and the OctoMap re-posed by the
corrections has fewer occupied voxels than the same clouds left where they were first put."""
import os
import subprocess
import threading
import time
import unittest

import numpy as np
import rosbag
import rosgraph
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from carve_bag_checks import ate_rmse, nodelet_diagnostics, pose_tuple
from carve_ros.msg import MapCorrection

IMAGE_TOPIC = "/camera/rgb/image_raw"
SOURCE_DIR = os.path.abspath(os.path.join(os.path.dirname(os.path.realpath(__file__)), "..", ".."))


def make_bag(dataset):
    """The orbit bag, made once (atomically) beside run_rostest.sh's bags."""
    bag_dir = os.environ.get("CARVE_TEST_BAG_DIR") or os.path.join(
        os.environ.get("ROS_HOME", "/tmp"), "test_bags")
    os.makedirs(bag_dir, exist_ok=True)
    name = "sim_" + "".join(c if c.isalnum() else "_" for c in dataset.split(":", 1)[1]) + ".bag"
    out = os.path.join(bag_dir, name)
    if not os.path.exists(out) or os.path.getsize(out) == 0:
        subprocess.check_call([os.path.join(SOURCE_DIR, "scripts", "carve"), "make-bag",
                               "--dataset", dataset, "--out", out + ".tmp"])
        os.replace(out + ".tmp", out)
    return out


def ground_truth(bag_file):
    """stamp (ns) -> world -> camera_gt position, from the bag's /tf."""
    positions = {}
    with rosbag.Bag(bag_file) as bag:
        for _, msg, _ in bag.read_messages(topics=["/tf"]):
            for t in msg.transforms:
                if t.child_frame_id.lstrip("/") == "camera_gt":
                    p = t.transform.translation
                    positions[t.header.stamp.to_nsec()] = (p.x, p.y, p.z)
    return positions


def position(pose):
    return (pose.position.x, pose.position.y, pose.position.z)


def subscribed(topic):
    _, subscribers, _ = rosgraph.Master("/loop_closure_test").getSystemState()
    return any(name == topic and nodes for name, nodes in subscribers)


class LoopClosureTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.lock = threading.Lock()
        cls.first_pose = {}    # stamp -> position as first published on `pose`
        cls.paths = []         # every `path`: stamp -> pose tuple
        cls.corrections = []
        cls.diag = {}          # "carve" / "octomap" / "raw" -> latest key -> value
        rospy.Subscriber("pose", PoseStamped, cls.on_pose, queue_size=1000)
        rospy.Subscriber("path", Path, cls.on_path, queue_size=100)
        rospy.Subscriber("map_correction", MapCorrection, cls.on_correction, queue_size=100)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=50)
        bag = make_bag(rospy.get_param("~dataset"))
        cls.gt = ground_truth(bag)
        deadline = time.time() + 60
        while time.time() < deadline and not (subscribed(IMAGE_TOPIC) and subscribed("/points")):
            time.sleep(0.5)
        time.sleep(2.0)
        rate = str(rospy.get_param("~rate", 0.5))
        start = time.time()
        subprocess.check_call(["rosbag", "play", "--clock", "-q", "--rate", rate, bag])
        rospy.loginfo("bag played in %.1f s", time.time() - start)
        # The tail window goes out once the stream is quiet (~image_timeout_s), then both maps
        # integrate every cloud and the last rebuild finishes.
        deadline = time.time() + 120
        settled = 0
        last = None
        while time.time() < deadline and not rospy.is_shutdown() and settled < 3:
            time.sleep(2.0)
            with cls.lock:
                carve = cls.diag.get("carve", {})
                octo, raw = cls.diag.get("octomap", {}), cls.diag.get("raw", {})
                now = (carve.get("frames published"), octo.get("clouds inserted"),
                       raw.get("clouds inserted"), octo.get("rebuilds"), len(cls.corrections))
                done = (now[1] is not None and now[2] is not None and
                        octo.get("rebuild running") == "no" and now[0] is not None and
                        int(now[0]) > 0)
            settled = settled + 1 if done and now == last else 0
            last = now
        time.sleep(2.5)  # one more diagnostics period after the last change
        with cls.lock:
            rospy.loginfo("CarveNodelet diagnostics: %s", cls.diag.get("carve"))
            rospy.loginfo("octomap diagnostics: %s", cls.diag.get("octomap"))
            rospy.loginfo("raw octomap diagnostics: %s", cls.diag.get("raw"))

    @classmethod
    def on_pose(cls, msg):
        with cls.lock:
            cls.first_pose.setdefault(msg.header.stamp.to_nsec(), position(msg.pose))

    @classmethod
    def on_path(cls, msg):
        poses = {p.header.stamp.to_nsec(): pose_tuple(p.pose) for p in msg.poses}
        with cls.lock:
            cls.paths.append(poses)

    @classmethod
    def on_correction(cls, msg):
        # Loops only: a re-level (kind "level", relevel_bag.test checks those) may come too.
        if msg.kind != "loop":
            return
        with cls.lock:
            cls.corrections.append(msg)

    @classmethod
    def on_diagnostics(cls, msg):
        found = nodelet_diagnostics(
            msg, octomap_key=lambda name: "raw" if "octomap_raw" in name else "octomap")
        with cls.lock:
            cls.diag.update(found)

    def ate(self, positions):
        stamps = sorted(s for s in positions if s in self.gt)
        self.assertGreater(len(stamps), 100, "too few poses with ground truth")
        est = np.array([positions[s][:3] for s in stamps])
        gt = np.array([self.gt[s] for s in stamps])
        return ate_rmse(est, gt), len(stamps)

    def test_1_loop_correction_arrives(self):
        with self.lock:
            corrections = list(self.corrections)
            published = set(self.first_pose)
        self.assertGreater(len(corrections), 0, "no MapCorrection arrived")
        rospy.loginfo("%d loop corrections; the first: %d keyframes, %.4f / %.3f deg, %.1f ms, graph "
                      "%d nodes / %d edges", len(corrections), len(corrections[0].keyframe_stamps),
                      corrections[0].correction_m, corrections[0].correction_deg,
                      corrections[0].optimisation_ms, corrections[0].graph_nodes,
                      corrections[0].graph_edges)
        for k, c in enumerate(corrections):
            self.assertEqual(c.kind, "loop")
            self.assertEqual(c.header.frame_id, "map")
            stamps = [s.to_nsec() for s in c.keyframe_stamps]
            self.assertEqual(len(stamps), len(set(stamps)), "a keyframe stamp listed twice")
            self.assertEqual(len(c.poses), len(stamps))
            # Stamps of the published clouds/poses, exactly.
            self.assertTrue(set(stamps) <= published, "stamps not published on pose")
            self.assertIn(c.stamp_a.to_nsec(), stamps)
            self.assertIn(c.stamp_b.to_nsec(), stamps)
            self.assertLess(c.stamp_a, c.stamp_b)
            self.assertEqual(c.loops_accepted, k + 1)
            self.assertGreater(c.correction_m, 0.0)
            # The graph as solved (keyframes up to stamp_b); the message lists the segment's
            # keyframes once the whole window was added.
            self.assertGreater(c.graph_nodes, 0)
            self.assertLessEqual(c.graph_nodes, len(stamps))
            self.assertGreaterEqual(c.graph_edges, c.graph_nodes)  # odometry chain + a loop

    def test_2_path_is_republished_corrected_and_closer_to_the_truth(self):
        with self.lock:
            corrections = list(self.corrections)
            paths = list(self.paths)
            first = dict(self.first_pose)
        self.assertGreater(len(corrections), 0)
        for c in (corrections[0], corrections[-1]):
            wanted = {s.to_nsec(): pose_tuple(p) for s, p in zip(c.keyframe_stamps, c.poses)}
            match = [p for p in paths
                     if all(s in p and np.allclose(p[s], q, atol=1e-9) for s, q in wanted.items())]
            self.assertTrue(match, "no path carries the correction's poses")
        # The correction moved the past: the republished poses differ from the first ones.
        last = corrections[-1]
        moved = max(np.linalg.norm(np.subtract(position(p), first[s.to_nsec()]))
                    for s, p in zip(last.keyframe_stamps, last.poses))
        self.assertGreater(moved, 1e-3)
        final = paths[-1]
        ate_final, n_final = self.ate(final)
        ate_first, n_first = self.ate(first)
        rospy.loginfo("ATE (sim3): %.4f over %d poses of the final path, %.4f over %d poses as "
                      "first published; keyframes moved up to %.4f by the last correction",
                      ate_final, n_final, ate_first, n_first, moved)
        self.assertLess(ate_final, ate_first)

    def test_3_corrected_map_has_fewer_occupied_voxels(self):
        with self.lock:
            octo, raw = dict(self.diag.get("octomap", {})), dict(self.diag.get("raw", {}))
        self.assertTrue(octo and raw, "no OctoMap diagnostics")
        rospy.loginfo("occupied voxels: %s corrected, %s as first published; %s keyframes re-posed",
                      octo.get("occupied voxels"), raw.get("occupied voxels"),
                      octo.get("keyframes re-posed"))
        self.assertGreater(int(octo["corrections applied"]), 0)
        self.assertGreater(int(octo["keyframes re-posed"]), 0)
        self.assertEqual(octo["corrections rejected"], "0")
        self.assertEqual(raw["corrections applied"], "0")
        # Every cloud received is inserted in both (each waits for TF at its own stamp only, so
        # the last ones of the bag too; the subscription is as deep as the integration queue).
        inserted = (int(octo["clouds inserted"]), int(raw["clouds inserted"]))
        received = (int(octo["clouds received"]), int(raw["clouds received"]))
        self.assertEqual(inserted, received)
        self.assertGreaterEqual(min(inserted), 285, inserted)
        self.assertLess(int(octo["occupied voxels"]), int(raw["occupied voxels"]))

    def test_4_diagnostics_count_the_loops(self):
        with self.lock:
            carve = dict(self.diag.get("carve", {}))
            corrections = len(self.corrections)
        self.assertEqual(carve.get("loop closure"), "on")
        self.assertEqual(int(carve["loops accepted"]), corrections)
        self.assertIn("loops rejected", carve)
        self.assertEqual(carve["loop closure errors"], "0")
        self.assertIn("last loop correction (m)", carve)


if __name__ == "__main__":
    rospy.init_node("loop_closure_test")
    rostest.rosrun("carve_ros", "loop_closure", LoopClosureTest)
