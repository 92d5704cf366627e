#!/usr/bin/python3
"""CarveNodelet + OctomapNodelet on a bag of the built-in scene (ground-truth engine)."""
import time
import unittest

import numpy as np
import rospy
import rostest
from std_srvs.srv import Trigger

from carve_bag_checks import OutputRecorder, ate_rmse, check_camera_info

CLOUD_FIELDS = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("rgb", 12, 7), ("confidence", 16, 7)]


class CarveSimBagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.rec = OutputRecorder()
        cls.min_frames = rospy.get_param("~min_frames", 20)
        cls.max_ate_m = rospy.get_param("~max_ate_m", 0.01)
        cls.camera_frame = rospy.get_param("~camera_frame", "camera_rgb_optical_frame")
        deadline = time.time() + rospy.get_param("~timeout_s", 120)
        while time.time() < deadline and not rospy.is_shutdown():
            with cls.rec.lock:
                if len(cls.rec.poses) >= cls.min_frames and len(cls.rec.info) >= cls.min_frames:
                    break
            time.sleep(0.2)
        time.sleep(1.0)  # let the last window's messages land

    def test_1_every_output_arrives(self):
        rec = self.rec
        for topic in ["depth", "camera_info", "points", "pose", "path", "window"]:
            self.assertIn(topic, rec.first_arrival, "no message on %s (have %s)" % (topic, list(rec.first_arrival)))
        self.assertGreaterEqual(len(rec.poses), self.min_frames)
        self.assertTrue(all(not w.rejected for w in rec.windows), [w.reject_reason for w in rec.windows])
        self.assertEqual(rec.windows[0].engine, "groundtruth")

    def test_2_depth_and_camera_info_match(self):
        rec = self.rec
        matched = 0
        for stamp, (header, width, height, encoding) in rec.depth.items():
            self.assertEqual(encoding, "32FC1")
            info = rec.info.get(stamp)
            self.assertIsNotNone(info, "no CameraInfo with the depth image's stamp")
            self.assertEqual(info.header.frame_id, header.frame_id)
            self.assertEqual((info.width, info.height), (width, height))
            check_camera_info(self, info)
            matched += 1
        self.assertGreater(matched, 0)

    def test_3_clouds_are_organised_xyz_rgb_confidence(self):
        self.assertGreater(len(self.rec.clouds), 0)
        for header, width, height, point_step, fields, is_dense in self.rec.clouds:
            self.assertGreater(height, 1, "cloud is not organised")
            self.assertEqual(point_step, 20)
            self.assertFalse(is_dense)
            self.assertEqual(fields, CLOUD_FIELDS)
            self.assertEqual(header.frame_id, self.camera_frame)

    def test_4_tf_resolves_at_image_stamps_and_ate_is_small(self):
        rec = self.rec
        est, gt = [], []
        for stamp_ns, (p, _) in sorted(rec.poses.items()):
            stamp = rospy.Time(0, stamp_ns)
            tf = rec.tf_buffer.lookup_transform("map", self.camera_frame, stamp, rospy.Duration(1.0))
            t = tf.transform.translation
            self.assertAlmostEqual(t.x, p[0], places=6)
            gt_tf = rec.tf_buffer.lookup_transform("world", "camera_gt", stamp, rospy.Duration(1.0))
            g = gt_tf.transform.translation
            est.append(p)
            gt.append((g.x, g.y, g.z))
        ate = ate_rmse(np.array(est), np.array(gt))
        rospy.loginfo("ATE (Sim(3)) over %d frames: %.5f m", len(est), ate)
        self.assertLess(ate, self.max_ate_m)

    def test_5_reset_clears_the_path(self):
        with self.rec.lock:
            self.assertGreater(self.rec.path_lengths[-1], 0, "no path before the reset")
        rospy.wait_for_service("/carve/reset", 10)
        response = rospy.ServiceProxy("/carve/reset", Trigger)()
        self.assertTrue(response.success, response.message)
        # The worker has reset when the service answers, and published the path empty (latched:
        # rviz and late subscribers see it so too).
        deadline = time.time() + 5.0
        while time.time() < deadline:
            with self.rec.lock:
                if self.rec.path_lengths[-1] == 0:
                    break
            time.sleep(0.1)
        with self.rec.lock:
            self.assertEqual(self.rec.path_lengths[-1], 0, "the path survived the reset")
        for name in ["/carve/pause", "/carve/resume"]:
            self.assertTrue(rospy.ServiceProxy(name, Trigger)().success)


if __name__ == "__main__":
    rospy.init_node("carve_sim_bag_test")
    rostest.rosrun("carve_ros", "carve_sim_bag", CarveSimBagTest)
