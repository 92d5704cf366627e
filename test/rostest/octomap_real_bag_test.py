#!/usr/bin/python3
"""CarveNodelet + OctomapNodelet in one manager on the real 7-Scenes bag (ground-truth engine):
the map topics arrive, projected_map marks the floor free and the walls occupied, ~save_map
writes a file OctoMap's own tools read, ~reset empties the map, and the trajectory matches the
bag's ground truth."""
import os
import subprocess
import tempfile
import time
import unittest

import numpy as np
import rospy
import rostest
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_srvs.srv import Empty
from visualization_msgs.msg import MarkerArray

from carve_bag_checks import OutputRecorder, ate_rmse
from carve_ros.msg import Octomap
from carve_ros.srv import SaveMap


def quaternion_matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def points_and_normals(depth, K, stride=4):
    """Camera-frame points and unit normals (central differences) of a depth image."""
    d = depth[::stride, ::stride].astype(np.float64)
    v, u = np.mgrid[0:d.shape[0], 0:d.shape[1]] * float(stride)
    p = np.stack([(u - K[2]) / K[0] * d, (v - K[5]) / K[4] * d, d], -1)
    n = np.cross(p[1:-1, 2:] - p[1:-1, :-2], p[2:, 1:-1] - p[:-2, 1:-1])
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    p, n = p[1:-1, 1:-1].reshape(-1, 3), n.reshape(-1, 3)
    ok = np.isfinite(p).all(1) & np.isfinite(n).all(1) & (p[:, 2] > 0)
    return p[ok], n[ok]


class OctomapRealBagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.rec = OutputRecorder()
        cls.latest = {}
        cls.depth_images = {}  # stamp (ns) -> published depth (float32 metres)
        cls.depth_info = {}

        def on_depth(msg):
            cls.depth_images[msg.header.stamp.to_nsec()] = np.frombuffer(msg.data, np.float32).reshape(
                msg.height, msg.width)

        rospy.Subscriber("depth", Image, on_depth, queue_size=50)
        rospy.Subscriber("depth/camera_info", CameraInfo,
                         lambda msg: cls.depth_info.__setitem__(msg.header.stamp.to_nsec(), msg.K), queue_size=50)
        for topic, kind in [("octomap_binary", Octomap), ("octomap_full", Octomap),
                            ("occupied_cells_vis_array", MarkerArray),
                            ("octomap_point_cloud_centers", PointCloud2), ("projected_map", OccupancyGrid)]:
            rospy.Subscriber(topic, kind, lambda msg, t=topic: cls.latest.__setitem__(t, msg), queue_size=2)
        # All 30 frames, or (when the first frames passed before the nodelets had loaded, as on a
        # cold disk cache right after a build) at least 20 and no new pose for 8 s.
        deadline = time.time() + 150
        last_count, last_change = 0, time.time()
        while time.time() < deadline and not rospy.is_shutdown():
            count = len(cls.rec.poses)
            if count != last_count:
                last_count, last_change = count, time.time()
            settled = count >= 20 and time.time() - last_change > 8.0
            if (count >= 28 or settled) and len(cls.latest) == 5:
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

    def test_1b_projected_map_floor_free_walls_occupied(self):
        """The map frame is levelled by gravity (map_alignment auto), the ground level found in the
        map, so projected_map is a floor plan: floor seen from above free, walls occupied. Floor and
        walls are told apart here by the published depth's own normals in the map frame."""
        grid = self.latest["projected_map"]
        cells = np.array(grid.data, dtype=np.int16).reshape(grid.info.height, grid.info.width)
        points, normals = [], []
        for stamp, depth in sorted(self.depth_images.items()):
            if stamp not in self.rec.poses or stamp not in self.depth_info:
                continue
            (t, q) = self.rec.poses[stamp]
            R = quaternion_matrix(q)
            p, n = points_and_normals(depth, self.depth_info[stamp])
            points.append(p @ R.T + np.array(t))
            normals.append(n @ R.T)
        self.assertGreater(len(points), 20, "too few depth images with poses")
        points, normals = np.concatenate(points), np.concatenate(normals)
        up = np.abs(normals[:, 2])
        horizontal, vertical = up > np.cos(np.radians(15)), up < np.sin(np.radians(10))
        # A levelled map: a good share of the surfaces face straight up or down.
        self.assertGreater(horizontal.mean(), 0.15, "map frame does not look levelled")
        z = points[:, 2]
        floor_z = np.percentile(z[horizontal], 5)
        floor = horizontal & (z < floor_z + 0.12)
        obstacle = ~floor & (z > floor_z + 0.15) & (z < floor_z + 1.9)

        def cell_set(mask):
            ix = np.floor((points[mask, 0] - grid.info.origin.position.x) / grid.info.resolution).astype(int)
            iy = np.floor((points[mask, 1] - grid.info.origin.position.y) / grid.info.resolution).astype(int)
            inside = (ix >= 0) & (iy >= 0) & (ix < grid.info.width) & (iy < grid.info.height)
            return set(zip(iy[inside], ix[inside]))

        obstacle_cells = cell_set(obstacle)
        floor_cells = cell_set(floor) - obstacle_cells  # floor under a table is rightly occupied
        wall_cells = cell_set(vertical & obstacle)
        self.assertGreater(len(floor_cells), 150, "too little floor seen")
        self.assertGreater(len(wall_cells), 100, "too little wall seen")
        floor_free = np.mean([cells[c] == 0 for c in floor_cells])
        walls_occupied = np.mean([cells[c] == 100 for c in wall_cells])
        stats = ("projected_map: %.1f %% of %d floor cells free, %.1f %% of %d wall cells occupied "
                 "(floor %.2f m below the first camera)" % (100 * floor_free, len(floor_cells),
                                                            100 * walls_occupied, len(wall_cells), -floor_z))
        print(stats, flush=True)
        self.assertGreater(floor_free, 0.85, stats)
        self.assertGreater(walls_occupied, 0.75, stats)

    def test_2_trajectory_matches_ground_truth(self):
        # The trajectory as the final path gives it: a re-level (MapCorrection kind level) rotates
        # the poses published before it, so the poses as first published are not one rigid frame.
        with self.rec.lock:
            path = dict(self.rec.path)
            first = {s: p for s, (p, _) in self.rec.poses.items()}
        est, gt, est_first = [], [], []
        for stamp_ns, p in sorted(path.items()):
            g = self.rec.tf_buffer.lookup_transform("world", "camera_gt", rospy.Time(0, stamp_ns),
                                                    rospy.Duration(1.0)).transform.translation
            est.append(p)
            est_first.append(first.get(stamp_ns, p))
            gt.append((g.x, g.y, g.z))
        self.assertGreaterEqual(len(est), 20, "too few poses published")
        ate = ate_rmse(np.array(est), np.array(gt))
        rospy.loginfo("real bag ATE (Sim(3)) over %d frames: %.6f m (as first published: %.6f m)",
                      len(est), ate, ate_rmse(np.array(est_first), np.array(gt)))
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
