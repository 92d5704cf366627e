#!/usr/bin/python3
"""OctomapNodelet integrates a window's clouds once the window is out (see octomap_hold.test)."""
import time
import unittest

import rospy
import rostest
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2

from carve_ros.msg import Window
from carve_bag_checks import nodelet_diagnostics
# CarveNodelet's organised cloud of a frontal wall, TF, and the polling helper.
from map_correction_test import CAMERA_FRAME, WALL_X, transform, wait_for, wall_cloud

HOLD_S = 8.0       # ~integration_hold_s in octomap_hold.test
QUEUE_SIZE = 3     # ~queue_size
DIAGNOSTICS_S = 1.0


class OctomapHoldTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.diag = {}
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=20)
        cls.cloud_pub = rospy.Publisher("/points", PointCloud2, queue_size=20)
        cls.window_pub = rospy.Publisher("/window", Window, queue_size=10)
        cls.tf_pub = tf2_ros.TransformBroadcaster()
        wait_for(lambda: cls.cloud_pub.get_num_connections() > 0 and
                 cls.window_pub.get_num_connections() > 0 and
                 cls.tf_pub.pub_tf.get_num_connections() > 0, 30, "the nodelet's subscriptions")
        time.sleep(1.0)
        cls.base = rospy.Time.now()
        cls.frame = 0
        # The first window of a chain is announced before its clouds (Window.map_reset).
        cls.window([cls.stamp(0)], map_reset=True)

    @classmethod
    def on_diagnostics(cls, msg):
        found = nodelet_diagnostics(msg)
        if "octomap" in found:
            cls.diag = found["octomap"]

    @classmethod
    def stamp(cls, frame):
        return cls.base + rospy.Duration(0.1 * frame)

    @classmethod
    def window(cls, stamps, map_reset=False):
        msg = Window()
        msg.header.stamp, msg.header.frame_id = stamps[-1], "map"
        msg.engine, msg.frame_stamps, msg.map_reset = "groundtruth", stamps, map_reset
        cls.window_pub.publish(msg)

    @classmethod
    def clouds(cls, n, gap_s=0.1):
        """n clouds as CarveNodelet publishes them: TF, then the cloud; their stamps."""
        stamps = []
        for _ in range(n):
            cls.frame += 1
            stamp = cls.stamp(cls.frame)
            centre = (0.02 * cls.frame, 0.0, 0.8)
            cls.tf_pub.sendTransform(transform("map", CAMERA_FRAME, stamp, centre))
            time.sleep(0.05)
            cls.cloud_pub.publish(wall_cloud(stamp, WALL_X - centre[0]))
            stamps.append(stamp)
            time.sleep(gap_s)
        return stamps

    def count(self, key):
        return int(self.diag.get(key, "0"))

    def settled(self, received):
        """Diagnostics have seen `received` clouds and none waits for TF any more."""
        wait_for(lambda: self.count("clouds received") == received and
                 self.count("waiting for TF (clouds, corrections)") == 0, 10,
                 "%d clouds received (diagnostics: %s)" % (received, self.diag))
        time.sleep(2 * DIAGNOSTICS_S)

    def test_1_a_window_s_clouds_wait_for_its_window_message(self):
        stamps = self.clouds(2)
        self.settled(2)
        self.assertEqual(self.count("clouds inserted"), 0,
                         "integrated before the window was out: %s" % self.diag)
        self.window(stamps)
        wait_for(lambda: self.count("clouds inserted") == 2, HOLD_S / 2,
                 "the window message to release both clouds (diagnostics: %s)" % self.diag)
        self.assertGreaterEqual(self.count("clouds held for their window"), 1, self.diag)
        self.assertEqual(self.count("holds ended by ~integration_hold_s"), 0, self.diag)

    def test_2_without_its_window_a_cloud_is_integrated_after_the_hold(self):
        start = time.time()
        self.clouds(1)
        self.settled(3)
        self.assertEqual(self.count("clouds inserted"), 2, self.diag)
        wait_for(lambda: self.count("clouds inserted") == 3, HOLD_S + 5,
                 "the hold to end (diagnostics: %s)" % self.diag)
        self.assertGreaterEqual(time.time() - start, HOLD_S - DIAGNOSTICS_S)
        self.assertEqual(self.count("holds ended by ~integration_hold_s"), 1, self.diag)

    def test_3_a_full_queue_ends_the_hold_and_no_cloud_is_dropped(self):
        n = 2 * QUEUE_SIZE
        stamps = self.clouds(n, gap_s=0.15)
        self.settled(3 + n)
        self.assertGreaterEqual(self.count("holds ended early (queue full, reset)"), 1, self.diag)
        self.assertGreater(self.count("clouds inserted"), 3, "the queue's overflow went early")
        self.window(stamps)
        wait_for(lambda: self.count("clouds inserted") == 3 + n, HOLD_S / 2,
                 "every cloud integrated (diagnostics: %s)" % self.diag)
        self.assertEqual(self.count("clouds dropped (behind)"), 0, self.diag)
        self.assertEqual(self.count("clouds rejected"), 0, self.diag)


if __name__ == "__main__":
    rospy.init_node("octomap_hold_test")
    rostest.rosrun("carve_ros", "octomap_hold", OctomapHoldTest)
