#!/usr/bin/python3
"""CarveNodelet with the tiny fixture network on a looping bag (see carve_tiny_loop.test)."""
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray

from carve_ros.msg import Window


class CarveTinyLoopTest(unittest.TestCase):
    def test_network_windows_and_loop_resets(self):
        windows, status = [], {}
        rospy.Subscriber("window", Window, windows.append, queue_size=50)

        def on_diagnostics(msg):
            for s in msg.status:
                if s.name.lstrip("/").startswith("carve") and "pipeline" in s.name:
                    status.update({kv.key: kv.value for kv in s.values})
        rospy.Subscriber("/diagnostics", DiagnosticArray, on_diagnostics, queue_size=10)
        deadline = time.time() + 240
        while time.time() < deadline and not rospy.is_shutdown():
            if len(windows) >= 2 and int(status.get("resets", "0")) >= 1:
                break
            time.sleep(0.5)
        self.assertGreaterEqual(len(windows), 2, "fewer than 2 windows from the network engine")
        self.assertEqual(windows[0].engine, "vggt")
        self.assertGreater(windows[0].inference_ms, 0.0)
        for w in windows:
            # A random-weight network predicts no plausible camera: every window must say why it
            # was rejected instead of publishing garbage geometry.
            if w.rejected:
                self.assertNotEqual(w.reject_reason, "")
        self.assertGreaterEqual(int(status.get("resets", "0")), 1, "no reset after the bag looped: %s" % status)
        self.assertEqual(status.get("engine"), "vggt")


if __name__ == "__main__":
    rospy.init_node("carve_tiny_loop_test")
    rostest.rosrun("carve_ros", "carve_tiny_loop", CarveTinyLoopTest)
