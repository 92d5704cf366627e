#!/usr/bin/python3
"""transport compressed vs raw on the same real frames: same outputs within JPEG noise; the
compressed pipeline's map and TF reach a separate process (this test) over loopback."""
import struct
import time
import unittest
import zlib

import numpy as np
import rosbag
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import CompressedImage

from carve_bag_checks import OutputRecorder, ate_rmse


COMPRESSED_TOPIC = "/cam_c/rgb/image_raw/compressed"


def bad_compressed(bag_file):
    """Hostile CompressedImages: truncated JPEG, garbage, a PNG header claiming 100000^2 px
    (a decompression bomb), a format that is not JPEG/PNG."""
    with rosbag.Bag(bag_file) as bag:
        good = next(m for _, m, _ in bag.read_messages([COMPRESSED_TOPIC]))

    def message(fmt, data):
        m = CompressedImage()
        m.header.frame_id = "camera_c_optical"
        m.format, m.data = fmt, data
        return m

    ihdr = struct.pack(">IIBBBBB", 100000, 100000, 8, 2, 0, 0, 0)
    bomb = (b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr +
            struct.pack(">I", zlib.crc32(b"IHDR" + ihdr)))
    return [message(good.format, bytes(good.data[:len(good.data) // 2])),
            message(good.format, bytes(range(256)) * 8),
            message("rgb8; png compressed bgr8", bomb),
            message("rgb8; tiff compressed", bytes(good.data))]


def topic_rate_bytes(bag_file, topic):
    """(bytes per second, bytes per message) of one topic's serialised messages; the rate is
    taken over the bag's duration, which spans count - 1 frame intervals."""
    sizes = []
    with rosbag.Bag(bag_file) as bag:
        for _, raw, _ in bag.read_messages(topics=[topic], raw=True):
            sizes.append(len(raw[1]))
        duration = bag.get_end_time() - bag.get_start_time()
    per_message = sum(sizes) / max(len(sizes), 1)
    frame_rate = (len(sizes) - 1) / duration if len(sizes) > 1 else 1.0
    return per_message * frame_rate, per_message


class CompressedBagTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.raw = OutputRecorder("/raw/")
        cls.comp = OutputRecorder("/compressed/")
        cls.maps = []
        cls.status = {}
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=20)
        pub = rospy.Publisher(COMPRESSED_TOPIC, CompressedImage, queue_size=20)
        cls.bad = bad_compressed(rospy.get_param("~compressed_bag"))
        deadline = time.time() + 20
        while time.time() < deadline and pub.get_num_connections() < 1:
            time.sleep(0.1)
        for msg in cls.bad:
            pub.publish(msg)
            time.sleep(0.1)
        # Whatever the Octomap type of this build (octomap_msgs or carve_ros): the bytes arrive.
        rospy.Subscriber("/compressed/octomap_binary", rospy.AnyMsg, cls.maps.append, queue_size=5)
        deadline = time.time() + 200
        last, stable_since = (-1, -1), time.time()
        while time.time() < deadline and not rospy.is_shutdown():
            with cls.raw.lock, cls.comp.lock:
                now = (len(cls.raw.poses), len(cls.comp.poses))
            if now != last:
                last, stable_since = now, time.time()
            # Both have output and nothing new came for a while (the bag ended, tails flushed).
            if min(now) >= 8 and time.time() - stable_since > 12:
                break
            time.sleep(0.5)

    @classmethod
    def on_diagnostics(cls, msg):
        for s in msg.status:
            if "compressed" in s.name and "pipeline" in s.name:
                cls.status = {kv.key: kv.value for kv in s.values}

    def test_0_corrupt_compressed_images_are_dropped_and_counted(self):
        count = int(self.status.get("bad inputs on " + COMPRESSED_TOPIC, "0"))
        rospy.loginfo("CarveNodelet (compressed) diagnostics: %s", self.status)
        self.assertEqual(count, len(self.bad), self.status.get("last bad input"))

    def ground_truth(self, rec, frame, stamps):
        out = []
        for stamp_ns in stamps:
            tf = rec.tf_buffer.lookup_transform("world", frame, rospy.Time(0, stamp_ns),
                                                rospy.Duration(1.0))
            t = tf.transform.translation
            out.append((t.x, t.y, t.z))
        return np.array(out)

    def test_1_same_trajectory_within_jpeg_noise(self):
        raw, comp = dict(self.raw.poses), dict(self.comp.poses)
        self.assertGreaterEqual(len(raw), 8)
        self.assertGreaterEqual(len(comp), 8)
        ate = {}
        for name, poses, frame in [("raw", raw, "camera_gt"), ("compressed", comp, "camera_gt_c")]:
            stamps = sorted(poses)
            est = np.array([poses[s][0] for s in stamps])
            ate[name] = ate_rmse(est, self.ground_truth(self.raw, frame, stamps))
        common = sorted(set(raw) & set(comp))
        rospy.loginfo("keyframes: raw %d, compressed %d, common %d; ATE raw %.5f m, compressed "
                      "%.5f m", len(raw), len(comp), len(common), ate["raw"], ate["compressed"])
        self.assertLess(abs(ate["raw"] - ate["compressed"]), 0.001)
        # The keyframe gate sees nearly the same images.
        self.assertGreaterEqual(len(common), 0.8 * max(len(raw), len(comp)))
        worst = max(np.linalg.norm(np.array(raw[s][0]) - np.array(comp[s][0])) for s in common)
        rospy.loginfo("largest position difference at a common keyframe: %.6f m", worst)
        self.assertLess(worst, 0.001)

    def test_2_bandwidth(self):
        raw_rate, raw_size = topic_rate_bytes(rospy.get_param("~shared_bag"), "/camera/rgb/image_raw")
        comp_rate, comp_size = topic_rate_bytes(rospy.get_param("~compressed_bag"),
                                                "/cam_c/rgb/image_raw/compressed")
        rospy.loginfo("colour per camera: raw %.0f B/frame (%.1f kB/s), compressed %.0f B/frame "
                      "(%.1f kB/s), %.1fx less", raw_size, raw_rate / 1e3, comp_size,
                      comp_rate / 1e3, raw_size / comp_size)
        self.assertLess(comp_size, raw_size / 3.0)

    def test_3_map_and_tf_reach_another_process(self):
        self.assertTrue(self.maps, "no octomap_binary from the compressed pipeline")
        self.assertGreater(len(self.maps[-1]._buff), 100)
        stamp = rospy.Time(0, max(self.comp.poses))
        tf = self.comp.tf_buffer.lookup_transform("map_c", "camera_c_optical", stamp,
                                                  rospy.Duration(1.0))
        p = self.comp.poses[max(self.comp.poses)][0]
        self.assertAlmostEqual(tf.transform.translation.x, p[0], places=6)


if __name__ == "__main__":
    rospy.init_node("compressed_bag_test")
    rostest.rosrun("carve_ros", "compressed_bag", CompressedBagTest)
