#!/usr/bin/python3
"""Hostile messages into a running bag.launch (see hostile_messages.test)."""
import struct
import time
import unittest

import rosnode
import rospy
import rostest
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TransformStamped
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField

from carve_bag_checks import OutputRecorder

IMAGE_TOPIC = "/camera/rgb/image_raw"
DEPTH_TOPIC = "/camera/depth/image_raw"
INFO_TOPIC = "/camera/rgb/camera_info"
HOSTILE_FRAME = "hostile_frame"


def image(width, height, encoding, step, size, big_endian=0):
    msg = Image()
    msg.header.frame_id = "camera_rgb_optical_frame"
    msg.width, msg.height, msg.encoding, msg.step = width, height, encoding, step
    msg.is_bigendian = big_endian
    msg.data = bytes(size)
    return msg


def bad_images():
    """Each one must be dropped with a reason, none may crash."""
    return [
        image(64, 48, "rgb8", 192, 192 * 48 - 1),           # one byte short
        image(64, 48, "rgb8", 100, 100 * 48),                # step < width * 3
        image(2 ** 30, 1, "rgba8", 0, 0),                    # width * 4 wraps in uint32
        image(0, 0, "rgb8", 0, 0),                           # empty
        image(64, 48, "yuv422_weird", 128, 128 * 48),        # unknown encoding
        image(2 ** 31, 2 ** 31, "mono8", 2 ** 31, 16),       # huge claimed size
        image(2, 20000, "mono8", 2, 40000),                  # absurd aspect ratio
        image(64, 48, "rgb8", 0xFFFFFFFF, 1024),             # step near 2^32
    ]


def bad_depths():
    return [
        image(64, 48, "32FC1", 256, 255 * 48),               # short
        image(64, 48, "16UC1", 64, 64 * 48),                 # step < width * 2
        image(64, 48, "bgr8", 192, 192 * 48),                # not a depth encoding
        image(2 ** 31, 3, "32FC1", 0, 0),                    # wrapping
    ]


def bad_infos():
    infos = []
    for k in ([0.0, 0, 32, 0, 50.0, 24, 0, 0, 1],            # fx = 0
              [-50.0, 0, 32, 0, 50.0, 24, 0, 0, 1],          # negative focal
              [float("nan"), 0, 32, 0, 50.0, 24, 0, 0, 1]):  # NaN
        info = CameraInfo()
        info.width, info.height, info.K = 64, 48, k
        infos.append(info)
    info = CameraInfo()
    info.width, info.height, info.K = 0, 0, [50.0, 0, 32, 0, 50.0, 24, 0, 0, 1]
    infos.append(info)
    return infos


def cloud(width, height, point_step, row_step, size, fields):
    msg = PointCloud2()
    msg.header.frame_id = HOSTILE_FRAME
    msg.width, msg.height, msg.point_step, msg.row_step = width, height, point_step, row_step
    msg.fields = [PointField(name, offset, datatype, 1) for name, offset, datatype in fields]
    msg.data = bytes(size)
    return msg


XYZ = [("x", 0, PointField.FLOAT32), ("y", 4, PointField.FLOAT32), ("z", 8, PointField.FLOAT32)]


def bad_clouds():
    return [
        cloud(100000, 1, 32, 0, 0, XYZ),                                   # sizes that lie
        cloud(10, 10, 32, 320, 3200, XYZ[:2] + [("z", 40, PointField.FLOAT32)]),  # offset > step
        cloud(10, 10, 32, 320, 3200, [("x", 0, PointField.FLOAT64)] + XYZ[1:]),   # x float64
        cloud(10, 10, 32, 320, 3200, XYZ[:2]),                             # no z
        cloud(2 ** 27, 64, 32, 2 ** 31, 64, XYZ),                          # row_step*height wraps
        cloud(10, 10, 0, 0, 100, XYZ),                                     # point_step 0
        cloud(10, 10, 32, 100, 1000, XYZ),                                 # point_step*width > row_step
    ]


class HostileMessagesTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.status = {}
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=20)
        cls.rec = OutputRecorder()
        static = tf2_ros.StaticTransformBroadcaster()
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = "map", HOSTILE_FRAME
        t.transform.rotation.w = 1.0
        static.sendTransform(t)
        pubs = {
            IMAGE_TOPIC: (rospy.Publisher(IMAGE_TOPIC, Image, queue_size=100), bad_images()),
            DEPTH_TOPIC: (rospy.Publisher(DEPTH_TOPIC, Image, queue_size=100), bad_depths()),
            INFO_TOPIC: (rospy.Publisher(INFO_TOPIC, CameraInfo, queue_size=100), bad_infos()),
            "/points": (rospy.Publisher("/points", PointCloud2, queue_size=100), bad_clouds()),
        }
        deadline = time.time() + 20
        while time.time() < deadline and any(p.get_num_connections() == 0 for p, _ in pubs.values()):
            time.sleep(0.1)
        time.sleep(1.0)
        cls.sent = {}
        for topic, (pub, messages) in pubs.items():
            for msg in messages:
                pub.publish(msg)
                time.sleep(0.1)  # within every subscriber queue
            cls.sent[topic] = len(messages)
        # Then the bag plays (delay 12 s): wait for its outputs to land.
        deadline = time.time() + 150
        while time.time() < deadline and not rospy.is_shutdown():
            with cls.rec.lock:
                if len(cls.rec.poses) >= 36:
                    break
            time.sleep(0.2)
        time.sleep(4.0)  # a map publish period and a diagnostics period

    @classmethod
    def on_diagnostics(cls, msg):
        for s in msg.status:
            name = s.name.lstrip("/")
            if "pipeline" in name:
                cls.status["carve"] = {kv.key: kv.value for kv in s.values}
            elif name.endswith(": octomap") or name == "octomap":
                cls.status["octomap"] = {kv.key: kv.value for kv in s.values}

    def test_1_manager_stays_up(self):
        self.assertTrue(rosnode.rosnode_ping("/carve_manager", max_count=1), "the manager died")

    def test_2_every_bad_message_is_counted_by_topic(self):
        carve = self.status.get("carve", {})
        rospy.loginfo("CarveNodelet diagnostics: %s", carve)
        rospy.loginfo("OctomapNodelet diagnostics: %s", self.status.get("octomap", {}))
        for topic in (IMAGE_TOPIC, DEPTH_TOPIC, INFO_TOPIC):
            count = int(carve.get("bad inputs on " + topic, "0"))
            self.assertGreaterEqual(count, self.sent[topic], "%s: %s" % (topic, carve))
        self.assertEqual(carve.get("errors caught"), "0", carve)
        octomap = self.status.get("octomap", {})
        self.assertGreaterEqual(int(octomap.get("clouds rejected", "0")), self.sent["/points"], octomap)
        self.assertEqual(octomap.get("errors caught"), "0", octomap)

    def test_3_the_bag_that_follows_still_maps(self):
        rec = self.rec
        self.assertGreaterEqual(len(rec.poses), 36)
        self.assertIn("depth", rec.first_arrival)
        self.assertIn("points", rec.first_arrival)
        self.assertTrue(all(not w.rejected for w in rec.windows), [w.reject_reason for w in rec.windows])
        octomap = self.status.get("octomap", {})
        self.assertGreater(int(octomap.get("clouds inserted", "0")), 30, octomap)
        self.assertGreater(int(octomap.get("occupied voxels", "0")), 100, octomap)


if __name__ == "__main__":
    rospy.init_node("hostile_messages_test")
    rostest.rosrun("carve_ros", "hostile_messages", HostileMessagesTest)
