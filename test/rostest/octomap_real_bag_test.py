#!/usr/bin/python3
"""CarveNodelet + OctomapNodelet in one manager on the real 7-Scenes bag (ground-truth engine):
the map topics arrive, ~save_map writes a file OctoMap's own tools read, ~reset empties the map,
and the trajectory matches the bag's ground truth."""
import os
import subprocess
import tempfile
import time
import unittest

import numpy as np
import rospy
import rostest
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import PointCloud2
from std_srvs.srv import Empty
from visualization_msgs.msg import MarkerArray

from carve_bag_checks import OutputRecorder, ate_rmse
from carve_ros.msg import Octomap
from carve_ros.srv import SaveMap


class OctomapRealBagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.rec = OutputRecorder()
        cls.latest = {}
        for topic, kind in [("octomap_binary", Octomap), ("octomap_full", Octomap),
                            ("occupied_cells_vis_array", MarkerArray),
                            ("octomap_point_cloud_centers", PointCloud2), ("projected_map", OccupancyGrid)]:
            rospy.Subscriber(topic, kind, lambda msg, t=topic: cls.latest.__setitem__(t, msg), queue_size=2)
        deadline = time.time() + 150
        while time.time() < deadline and not rospy.is_shutdown():
            if len(cls.rec.poses) >= 28 and len(cls.latest) == 5:
                break
            time.sleep(0.2)
        time.sleep(2.5)  # one more publish period after the last cloud

    def test_1_map_topics_arrive(self):
        self.assertEqual(sorted(self.latest), sorted(["octomap_binary", "octomap_full", "occupied_cells_vis_array",
                                                      "octomap_point_cloud_centers", "projected_map"]))
        binary = self.latest["octomap_binary"]
        self.assertTrue(binary.binary)
        self.assertEqual(binary.id, "OcTree")
        self.assertAlmostEqual(binary.resolution, 0.05)
        self.assertGreater(len(binary.data), 1000)
        self.assertGreater(self.latest["octomap_point_cloud_centers"].width, 100)
        grid = self.latest["projected_map"]
        cells = np.array(grid.data)
        # The map frame is the first camera's optical frame (z = viewing direction, no gravity),
        # so the projection along z is bounded by occupancy_max_z = 1.5 m: free space in front of
        # the camera, occupied where surfaces come closer.
        stats = "free %d, occupied %d, unknown %d" % ((cells == 0).sum(), (cells == 100).sum(), (cells == -1).sum())
        self.assertGreater((cells == 0).sum(), 10, "too few free cells in projected_map: " + stats)
        self.assertGreater((cells == 100).sum(), 100, "too few occupied cells in projected_map: " + stats)

    def test_2_trajectory_matches_ground_truth(self):
        est, gt = [], []
        for stamp_ns, (p, _) in sorted(self.rec.poses.items()):
            g = self.rec.tf_buffer.lookup_transform("world", "camera_gt", rospy.Time(0, stamp_ns),
                                                    rospy.Duration(1.0)).transform.translation
            est.append(p)
            gt.append((g.x, g.y, g.z))
        ate = ate_rmse(np.array(est), np.array(gt))
        rospy.loginfo("real bag ATE (Sim(3)) over %d frames: %.6f m", len(est), ate)
        self.assertLess(ate, 0.01)

    def test_3_save_map_then_reset(self):
        path = os.path.join(tempfile.mkdtemp(), "map.bt")
        rospy.wait_for_service("/octomap/save_map", 10)
        response = rospy.ServiceProxy("/octomap/save_map", SaveMap)(path)
        self.assertTrue(response.success, response.message)
        with open(path, "rb") as f:
            self.assertTrue(f.read(64).startswith(b"# Octomap OcTree binary file"))
        # OctoMap's own tools read it back: convert_octree reads the .bt, and the converted map
        # compares equal to itself (KLD 0) with compare_octrees.
        converted = path.replace(".bt", ".ot")
        out = subprocess.run(["convert_octree", path, converted], capture_output=True, text=True, timeout=120)
        self.assertEqual(out.returncode, 0, out.stdout + out.stderr)
        self.assertIn("Reading binary octree type OcTree", out.stdout + out.stderr)
        out = subprocess.run(["compare_octrees", converted, converted], capture_output=True, text=True,
                             timeout=120)
        self.assertEqual(out.returncode, 0, out.stdout + out.stderr)
        self.assertIn("KLD: 0", out.stdout)
        bad = rospy.ServiceProxy("/octomap/save_map", SaveMap)(path + ".txt")
        self.assertFalse(bad.success)
        self.assertIn(".txt", bad.message)
        rospy.ServiceProxy("/octomap/reset", Empty)()
        self.latest.pop("octomap_binary", None)
        deadline = time.time() + 10
        while "octomap_binary" not in self.latest and time.time() < deadline:
            time.sleep(0.1)
        self.assertIn("octomap_binary", self.latest, "no map published after ~reset")
        self.assertLess(len(self.latest["octomap_binary"].data), 64, "map not empty after ~reset")


if __name__ == "__main__":
    rospy.init_node("octomap_real_bag_test")
    rostest.rosrun("carve_ros", "octomap_real_bag", OctomapRealBagTest)
