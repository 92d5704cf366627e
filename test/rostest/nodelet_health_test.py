#!/usr/bin/python3
"""Checks CarveNodelet's diagnostics: healthy with images, a named ERROR when misconfigured."""
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import CameraInfo, Image


class NodeletHealthTest(unittest.TestCase):
    def setUp(self):
        self.statuses = {}
        rospy.Subscriber("/diagnostics", DiagnosticArray, self.on_diagnostics)
        # Everything the ground-truth engine needs: image, metric depth, CameraInfo, GT TF.
        self.image_pub = rospy.Publisher("/good/image", Image, queue_size=4)
        self.depth_pub = rospy.Publisher("/good/depth_in", Image, queue_size=4)
        self.info_pub = rospy.Publisher("/good/info_in", CameraInfo, queue_size=4)
        self.tf_pub = tf2_ros.TransformBroadcaster()
        self.rng = np.random.default_rng(0)
        self.count = 0

    def on_diagnostics(self, msg):
        for status in msg.status:
            self.statuses[status.name] = status

    def find(self, prefix):
        for name, status in self.statuses.items():
            if name.lstrip("/").startswith(prefix.lstrip("/")) and "pipeline" in name:
                return status
        return None

    def publish_image(self):
        stamp = rospy.Time.now()
        w, h = 64, 48
        img = Image()
        img.header.stamp = stamp
        img.header.frame_id = "camera_optical"
        img.height, img.width, img.encoding, img.step = h, w, "rgb8", w * 3
        img.data = self.rng.integers(0, 255, size=h * w * 3, dtype=np.uint8).tobytes()
        depth = Image()
        depth.header = img.header
        depth.height, depth.width, depth.encoding, depth.step = h, w, "16UC1", w * 2
        depth.data = np.full(h * w, 1500, dtype="<u2").tobytes()
        info = CameraInfo()
        info.header = img.header
        info.width, info.height = w, h
        info.K = [60.0, 0, 31.5, 0, 60.0, 23.5, 0, 0, 1]
        tf = TransformStamped()
        tf.header.stamp = stamp
        tf.header.frame_id = "world"
        tf.child_frame_id = "camera_gt"
        tf.transform.translation.x = 0.05 * self.count
        tf.transform.rotation.w = 1.0
        self.count += 1
        self.tf_pub.sendTransform(tf)
        self.info_pub.publish(info)
        self.depth_pub.publish(depth)
        self.image_pub.publish(img)

    def test_health(self):
        deadline = time.time() + 60
        good = bad = None
        while time.time() < deadline and not rospy.is_shutdown():
            self.publish_image()
            time.sleep(0.1)
            good, bad = self.find("/good/carve"), self.find("/bad/carve")
            if good and bad and good.level == DiagnosticStatus.OK:
                break
        self.assertIsNotNone(good, "no diagnostics from /good/carve: %s" % list(self.statuses))
        self.assertEqual(good.level, DiagnosticStatus.OK, good.message)
        values = {kv.key: kv.value for kv in good.values}
        self.assertGreater(int(values["images received"]), 0)
        self.assertIsNotNone(bad, "no diagnostics from /bad/carve (it must stay up)")
        self.assertEqual(bad.level, DiagnosticStatus.ERROR)
        self.assertIn("~weights", bad.message)


if __name__ == "__main__":
    rospy.init_node("nodelet_health_test")
    rostest.rosrun("carve_ros", "nodelet_health", NodeletHealthTest)
