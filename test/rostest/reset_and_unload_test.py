#!/usr/bin/python3
"""~reset and nodelet unload while windows run (see reset_and_unload.test)."""
import subprocess
import threading
import time
import unittest

import rosnode
import rospy
import rostest
from std_srvs.srv import Trigger

from carve_ros.msg import Window


class ResetAndUnloadTest(unittest.TestCase):
    def test_reset_then_unload_mid_window(self):
        lock = threading.Lock()
        windows = []  # (wall time of arrival, Window)

        def on_window(msg):
            with lock:
                windows.append((time.time(), msg))

        rospy.Subscriber("window", Window, on_window, queue_size=50)
        deadline = time.time() + 200
        while time.time() < deadline and not rospy.is_shutdown():
            with lock:
                if len(windows) >= 2:
                    break
            time.sleep(0.1)
        with lock:
            self.assertGreaterEqual(len(windows), 2, "no windows from the network engine")
            window_s = windows[-1][0] - windows[-2][0]
        rospy.loginfo("one window every %.2f s", window_s)

        # ~reset mid-window: answered only once the worker reset (the window in flight is
        # abandoned), and nothing of the old chain comes out afterwards.
        rospy.wait_for_service("/carve/reset", 10)
        time.sleep(window_s / 2)
        with lock:
            segment_before = max(w.segment for _, w in windows)
        start = time.time()
        response = rospy.ServiceProxy("/carve/reset", Trigger)()
        answered = time.time()
        rospy.loginfo("~reset answered in %.3f s: %s", answered - start, response.message)
        self.assertTrue(response.success, response.message)
        time.sleep(max(2.0, 1.5 * window_s))
        with lock:
            after = [w for t, w in windows if t > answered]
        self.assertTrue(after, "no window after the reset")
        # Every window after the answer belongs to the new segment (the random-weight network's
        # windows are rejected, so none starts a map: a rejected window reports the segment it
        # was tried in).
        self.assertEqual([w.window_id for w in after if w.segment <= segment_before], [],
                         "windows of the old chain published after the reset")

        # nodelet unload in the middle of a window: within 2 s, and the manager lives on.
        with lock:
            last = windows[-1][0]
        time.sleep(max(0.0, last + window_s / 2 - time.time()))
        start = time.time()
        subprocess.run(["/usr/lib/nodelet/nodelet", "unload", "/carve", "/carve_manager"], check=True,
                       timeout=30, stdout=subprocess.DEVNULL)
        unload_s = time.time() - start
        rospy.loginfo("nodelet unload mid-window took %.3f s (windows take %.2f s)", unload_s, window_s)
        self.assertLess(unload_s, 2.0)
        self.assertTrue(rosnode.rosnode_ping("/carve_manager", max_count=1), "the manager died")


if __name__ == "__main__":
    rospy.init_node("reset_and_unload_test")
    rostest.rosrun("carve_ros", "reset_and_unload", ResetAndUnloadTest)
