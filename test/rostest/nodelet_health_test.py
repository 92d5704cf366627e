#!/usr/bin/python3
"""Checks CarveNodelet's diagnostics: healthy with images, a named ERROR when misconfigured."""
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import Image


class NodeletHealthTest(unittest.TestCase):
    def setUp(self):
        self.statuses = {}
        rospy.Subscriber("/diagnostics", DiagnosticArray, self.on_diagnostics)
        self.image_pub = rospy.Publisher("/good/image", Image, queue_size=4)

    def on_diagnostics(self, msg):
        for status in msg.status:
            self.statuses[status.name] = status

    def find(self, prefix):
        for name, status in self.statuses.items():
            if name.lstrip("/").startswith(prefix.lstrip("/")) and "pipeline" in name:
                return status
        return None

    def publish_image(self):
        img = Image()
        img.header.stamp = rospy.Time.now()
        img.header.frame_id = "camera_optical"
        img.height, img.width, img.encoding, img.step = 48, 64, "rgb8", 64 * 3
        img.data = bytes(48 * 64 * 3)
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
