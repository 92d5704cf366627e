#!/usr/bin/python3
"""A looping bag keeps the map alive across loops (see bag_loop_map.test)."""
import threading
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from visualization_msgs.msg import MarkerArray

from carve_ros.msg import Window


class BagLoopMapTest(unittest.TestCase):
    def test_map_is_cleared_and_rebuilt_at_every_loop(self):
        lock = threading.Lock()
        status, windows, markers = {}, [], []

        def on_diagnostics(msg):
            for s in msg.status:
                if s.name.lstrip("/").startswith("octomap"):
                    with lock:
                        status.update({kv.key: kv.value for kv in s.values})

        def on_markers(msg):
            occupied = sum(len(m.points) for m in msg.markers)
            with lock:
                markers.append((int(status.get("resets", "0")), occupied))

        rospy.Subscriber("/diagnostics", DiagnosticArray, on_diagnostics, queue_size=20)
        rospy.Subscriber("window", Window, lambda w: windows.append(w), queue_size=50)
        rospy.Subscriber("occupied_cells_vis_array", MarkerArray, on_markers, queue_size=10)
        deadline = time.time() + 200
        while time.time() < deadline and not rospy.is_shutdown():
            with lock:
                if int(status.get("resets", "0")) >= 2 and any(r >= 2 and n > 100 for r, n in markers):
                    break
            time.sleep(0.5)
        time.sleep(3.0)
        with lock:
            rospy.loginfo("octomap diagnostics: %s", status)
            rospy.loginfo("(resets, occupied voxels) of each marker message: %s", markers)
            self.assertGreaterEqual(int(status.get("resets", "0")), 2, status)
            self.assertIn("started segment", status.get("last reset", ""), status)
            # After the second loop the map is rebuilt from new clouds, not frozen.
            self.assertTrue(any(r >= 2 and n > 100 for r, n in markers), markers)
            self.assertEqual(status.get("errors caught"), "0", status)
        resets = [w for w in windows if w.map_reset]
        self.assertGreaterEqual(len(resets), 2, "CarveNodelet did not announce the new map frames")
        self.assertEqual(len({w.segment for w in resets}), len(resets), "one announcement per segment")


if __name__ == "__main__":
    rospy.init_node("bag_loop_map_test")
    rostest.rosrun("carve_ros", "bag_loop_map", BagLoopMapTest)
