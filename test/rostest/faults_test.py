#!/usr/bin/python3
"""A covered lens, offset depth stamps and a TF gap in one bag (see faults.test)."""
import time
import unittest

import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray

from carve_bag_checks import OutputRecorder

FIRST_STAMP_S, PERIOD_S = 2.0, 0.1  # the built-in scene's bag: frame i at 2.0 + 0.1 i
DARK = (12, 24)
TF_GAP = (30, 33)
MAX_REJECTED = 3


def frame_of(stamp_ns):
    return int(round((stamp_ns * 1e-9 - FIRST_STAMP_S) / PERIOD_S))


class FaultsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.status = {}
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=20)
        cls.rec = OutputRecorder()
        deadline = time.time() + 150
        while time.time() < deadline and not rospy.is_shutdown():
            with cls.rec.lock:
                if any(frame_of(s) >= 38 for s in cls.rec.poses):
                    break
            time.sleep(0.2)
        time.sleep(8.0)  # the tail window (idle flush) and a diagnostics period
        with cls.rec.lock:
            cls.frames = sorted(frame_of(s) for s in cls.rec.poses)
            cls.windows = list(cls.rec.windows)
        rospy.loginfo("frames with a pose: %s", cls.frames)
        for w in cls.windows:
            rospy.loginfo("window %d: segment %d new %s (%s) rejected %s %s", w.window_id, w.segment,
                          w.new_segment, w.segment_reason, w.rejected, w.reject_reason)

    @classmethod
    def on_diagnostics(cls, msg):
        for s in msg.status:
            if "pipeline" in s.name:
                cls.status = {kv.key: kv.value for kv in s.values}

    def test_1_the_covered_lens_is_rejected_and_the_chain_restarts_by_itself(self):
        rejected = [w for w in self.windows if w.rejected]
        self.assertGreaterEqual(len(rejected), MAX_REJECTED, "the dark frames were not rejected")
        recoveries = [w for w in self.windows if w.new_segment and w.segment > 0]
        self.assertTrue(recoveries, "no new segment after the covered lens")
        self.assertTrue(recoveries[0].segment_reason.startswith("recovery after"), recoveries[0].segment_reason)
        self.assertGreaterEqual(int(self.status.get("recoveries (chain restarted)", "0")), 1, self.status)
        # Poses before the stretch and again after it: the map did not freeze.
        self.assertTrue(any(f < DARK[0] for f in self.frames), self.frames)
        after = [f for f in self.frames if DARK[1] <= f < TF_GAP[0]]
        self.assertGreaterEqual(len(after), 3, "mapping did not resume after the lens was uncovered: %s" % self.frames)
        # Within max_rejected_windows + 1 windows of the stretch's end (3 new frames a window).
        self.assertLessEqual(min(after) - DARK[1], 3 * (MAX_REJECTED + 1), self.frames)

    def test_2_depth_3_ms_off_still_gives_metric_scale(self):
        self.assertEqual(self.status.get("scale is metric"), "yes", self.status)
        accepted = [w for w in self.windows if not w.rejected and w.poses]
        self.assertTrue(accepted)
        self.assertEqual(accepted[-1].scale_mode, "metric_depth")
        unpaired = [v for k, v in self.status.items() if k.startswith("images unpaired within")]
        self.assertTrue(unpaired, self.status)
        self.assertLessEqual(int(unpaired[0]), 2, self.status)

    def test_3_mapping_resumes_after_the_tf_gap(self):
        # Frames inside the gap wait for TF (bounded by tf_timeout_s); those that TF reaches in
        # time get a pose interpolated across the gap, the others are dropped and counted.
        # Either way the frames after it are mapped.
        self.assertGreaterEqual(len([f for f in self.frames if f >= TF_GAP[1]]), 4, self.frames)
        self.assertEqual(self.status.get("errors caught"), "0", self.status)


if __name__ == "__main__":
    rospy.init_node("faults_test")
    rostest.rosrun("carve_ros", "faults", FaultsTest)
