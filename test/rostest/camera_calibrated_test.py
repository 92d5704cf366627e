#!/usr/bin/python3
"""Calibrated intrinsics, image_proc rectification and IMU gravity through bag.launch."""
import math
import threading
import time
import unittest

import numpy as np
import rosbag
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Image, Imu

from carve_bag_checks import OutputRecorder, ate_rmse


def depth_metres(msg):
    """sensor_msgs/Image 16UC1 mm or 32FC1 m -> float array in metres, NaN invalid."""
    if msg.encoding == "16UC1":
        d = np.frombuffer(msg.data, dtype=np.uint16).reshape(msg.height, msg.step // 2)
        d = d[:, :msg.width].astype(np.float64) / 1000.0
    else:
        d = np.frombuffer(msg.data, dtype=np.float32).reshape(msg.height, msg.step // 4)
        d = d[:, :msg.width].astype(np.float64)
    d[~(d > 0)] = np.nan
    return d


def bag_depths(bag_file, topic="/camera/depth/image_raw"):
    with rosbag.Bag(bag_file) as bag:
        return {m.header.stamp.to_nsec(): depth_metres(m) for _, m, _ in bag.read_messages([topic])}


def abs_rel(depth, reference, percentile):
    """A percentile of |depth - reference| / reference over the pixels both have."""
    valid = np.isfinite(depth) & np.isfinite(reference)
    if valid.sum() < 100:
        return float("nan")
    return float(np.percentile(np.abs(depth[valid] - reference[valid]) / reference[valid],
                               percentile))


def bad_imus():
    """IMU messages the nodelet must drop and count: no acceleration (covariance -1), NaN, no
    frame to rotate it from."""
    none, nan, frameless = Imu(), Imu(), Imu()
    none.header.frame_id = nan.header.frame_id = "camera_imu_frame"
    none.linear_acceleration_covariance[0] = -1.0
    nan.linear_acceleration.z = float("nan")
    frameless.linear_acceleration.z = 9.81
    return [none, nan, frameless]


def up_angle_deg(q_parent_camera, q_world_camera):
    """Angle between the map's z and the world's z, both seen from the camera."""
    def rot(q):
        x, y, z, w = q
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    a = rot(q_parent_camera).T @ np.array([0.0, 0.0, 1.0])
    b = rot(q_world_camera).T @ np.array([0.0, 0.0, 1.0])
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b)))))


class CameraCalibratedTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.rec = OutputRecorder()
        cls.lock = threading.Lock()
        cls.depths = {}
        cls.status = {}
        rospy.Subscriber("depth", Image, cls.on_depth, queue_size=50)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=20)
        imu = rospy.Publisher("/camera/imu", Imu, queue_size=10)
        deadline = time.time() + 20
        while time.time() < deadline and imu.get_num_connections() < 1:
            time.sleep(0.1)
        cls.bad_imus = bad_imus()
        for msg in cls.bad_imus:
            imu.publish(msg)
            time.sleep(0.1)
        with rosbag.Bag(rospy.get_param("~camera_bag")) as bag:
            cls.calibration = next(m for _, m, _ in bag.read_messages(["/camera/rgb/camera_info"]))
        deadline = time.time() + 150
        while time.time() < deadline and not rospy.is_shutdown():
            with cls.rec.lock:
                if len(cls.rec.poses) >= 36 and len(cls.rec.info) >= 36:
                    break
            time.sleep(0.2)
        time.sleep(1.0)

    @classmethod
    def on_diagnostics(cls, msg):
        for s in msg.status:
            if "pipeline" in s.name:
                cls.status = {kv.key: kv.value for kv in s.values}

    @classmethod
    def on_depth(cls, msg):
        with cls.lock:
            if len(cls.depths) < 12:
                cls.depths[msg.header.stamp.to_nsec()] = depth_metres(msg)

    def test_1_calibration_is_used_and_the_estimate_reported(self):
        windows = [w for w in self.rec.windows if not w.rejected]
        self.assertTrue(windows, "no window")
        for w in windows:
            self.assertTrue(w.intrinsics_calibrated)
            for e in w.focal_error:
                # fov=0.1 corrupts the engine's own FoV by 10 %: its focal length is off by
                # 6-12 %, and reported, while the outputs use the calibration.
                self.assertTrue(0.04 < abs(e) < 0.2, "focal_error %.4f" % e)
        self.assertGreater(self.calibration.D[0], -0.5)
        self.assertLess(self.calibration.D[0], -0.05, "the bag's camera is not distorted")

    def test_2_published_k_is_the_rectified_calibration(self):
        p = self.calibration.P
        self.assertGreaterEqual(len(self.rec.info), 36)
        for info in self.rec.info.values():
            self.assertEqual((info.width, info.height),
                             (self.calibration.width, self.calibration.height))
            for got, want in [(info.K[0], p[0]), (info.K[4], p[5]), (info.K[2], p[2]),
                              (info.K[5], p[6])]:
                self.assertAlmostEqual(got, want, delta=1e-6 * want)
            self.assertEqual(tuple(info.D), (0.0,) * len(info.D))

    def test_3_rectified_depth_matches_the_undistorted_camera(self):
        pinhole = bag_depths(rospy.get_param("~pinhole_bag"))
        distorted = bag_depths(rospy.get_param("~camera_bag"))
        with self.lock:
            published = dict(self.depths)
        self.assertGreater(len(published), 5)
        errors = {"rectified 50%": [], "rectified 90%": [], "raw 50%": [], "raw 90%": []}
        for stamp, depth in published.items():
            self.assertIn(stamp, pinhole)
            for p in (50, 90):
                errors["rectified %d%%" % p].append(abs_rel(depth, pinhole[stamp], p))
                errors["raw %d%%" % p].append(abs_rel(distorted[stamp], pinhole[stamp], p))
        e = {k: float(np.nanmedian(v)) for k, v in errors.items()}
        rospy.loginfo("depth vs the undistorted camera, abs-rel (median / 90th percentile over "
                      "pixels): rectified %.4f / %.4f, distorted as it came %.4f / %.4f",
                      e["rectified 50%"], e["rectified 90%"], e["raw 50%"], e["raw 90%"])
        self.assertLess(e["rectified 50%"], 0.01)
        # Distortion moves the image's edges most: there the rectified camera must agree.
        self.assertLess(e["rectified 90%"], 0.5 * e["raw 90%"])

    def test_5_bad_imu_messages_are_dropped_and_counted(self):
        rospy.loginfo("diagnostics: %s", self.status)
        self.assertEqual(int(self.status.get("bad inputs on /camera/imu", "0")), len(self.bad_imus),
                         self.status.get("last bad input"))
        self.assertEqual(self.status.get("intrinsics"), "calibrated (camera_info)")

    def test_4_map_up_from_the_imu(self):
        resets = [w for w in self.rec.windows if w.map_reset]
        self.assertTrue(resets)
        self.assertEqual(resets[0].map_up_source, "imu")
        worst, est, gt = 0.0, [], []
        for stamp_ns, (p, q) in sorted(self.rec.poses.items()):
            tf = self.rec.tf_buffer.lookup_transform("world", "camera_gt", rospy.Time(0, stamp_ns),
                                                     rospy.Duration(1.0))
            r = tf.transform.rotation
            worst = max(worst, up_angle_deg(q, (r.x, r.y, r.z, r.w)))
            t = tf.transform.translation
            est.append(p)
            gt.append((t.x, t.y, t.z))
        ate = ate_rmse(np.array(est), np.array(gt))
        rospy.loginfo("map up vs true up: worst %.3f deg over %d poses; ATE %.5f m", worst,
                      len(est), ate)
        self.assertLess(worst, 1.0)
        self.assertLess(ate, 0.01)


if __name__ == "__main__":
    rospy.init_node("camera_calibrated_test")
    rostest.rosrun("carve_ros", "camera_calibrated", CameraCalibratedTest)
