#!/usr/bin/python3
"""OctomapNodelet re-poses its map on a MapCorrection (see map_correction.test)."""
import time
import unittest

import numpy as np
import rosnode
import rospy
import rostest
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Pose, TransformStamped
from sensor_msgs import point_cloud2
from sensor_msgs.msg import PointCloud2, PointField

from carve_ros.msg import MapCorrection
from carve_bag_checks import nodelet_diagnostics

WALL_X = 3.025  # a voxel centre at 5 cm: every wall point lies in one layer of voxels
DISPLACED_BY = 0.5
CAMERA_FRAME = "camera_rgb_optical_frame"
WIDTH, HEIGHT, FOCAL = 80, 60, 100.0
# map <- camera optical for a camera looking along map +x (x right = -y, y down = -z).
LOOK_X = (-0.5, 0.5, -0.5, 0.5)
# True camera centres; keyframe 2's TF claims it DISPLACED_BY further along x than it was.
TRUE_CENTRES = [(0.0, -0.2, 0.8), (0.15, 0.2, 0.8), (0.3, 0.0, 0.8), (0.45, 0.1, 0.8)]
DISPLACED = 2
CLOUD_DTYPE = np.dtype({"names": ["x", "y", "z", "rgb", "confidence"],
                        "formats": ["<f4", "<f4", "<f4", "<u4", "<f4"],
                        "offsets": [0, 4, 8, 16, 20], "itemsize": 32})


def wall_cloud(stamp, depth):
    """CarveNodelet's organised cloud (conversions.cpp toOrganisedCloud) of a frontal wall."""
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    data = np.zeros((HEIGHT, WIDTH), CLOUD_DTYPE)
    data["x"] = (u - WIDTH / 2) / FOCAL * depth
    data["y"] = (v - HEIGHT / 2) / FOCAL * depth
    data["z"] = depth
    data["rgb"] = 0xFFFFFFFF
    data["confidence"] = 1.0
    msg = PointCloud2()
    msg.header.stamp, msg.header.frame_id = stamp, CAMERA_FRAME
    msg.height, msg.width = HEIGHT, WIDTH
    msg.fields = [PointField(name, offset, PointField.FLOAT32, 1)
                  for name, offset in [("x", 0), ("y", 4), ("z", 8), ("rgb", 16), ("confidence", 20)]]
    msg.is_bigendian, msg.is_dense = False, False
    msg.point_step, msg.row_step = 32, 32 * WIDTH
    msg.data = data.tobytes()
    return msg


def pose(centre, q=LOOK_X):
    p = Pose()
    p.position.x, p.position.y, p.position.z = centre
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = q
    return p


def transform(parent, child, stamp, centre, q=LOOK_X):
    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = centre
    (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
     t.transform.rotation.w) = q
    return t


def wait_for(condition, timeout_s, what):
    deadline = time.time() + timeout_s
    while time.time() < deadline and not rospy.is_shutdown():
        if condition():
            return
        time.sleep(0.1)
    raise AssertionError("timed out after %.0f s waiting for %s" % (timeout_s, what))


class MapCorrectionTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.diag = {}
        cls.centres = None
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls.on_diagnostics, queue_size=20)
        rospy.Subscriber("/octomap_point_cloud_centers", PointCloud2, cls.on_centres, queue_size=2)
        cls.cloud_pub = rospy.Publisher("/points", PointCloud2, queue_size=10)
        cls.correction_pub = rospy.Publisher("/map_correction", MapCorrection, queue_size=10)
        cls.tf_pub = tf2_ros.TransformBroadcaster()
        cls.static_tf = tf2_ros.StaticTransformBroadcaster()
        # An odom frame for the correction that comes through TF (test_4).
        cls.static_tf.sendTransform(transform("map", "odom", rospy.Time(0), (DISPLACED_BY, 0, 0),
                                              (0, 0, 0, 1)))
        # The nodelet's TF listener too: a transform sent before it is connected is lost.
        wait_for(lambda: cls.cloud_pub.get_num_connections() > 0 and
                 cls.correction_pub.get_num_connections() > 0 and
                 cls.tf_pub.pub_tf.get_num_connections() > 0, 30, "the nodelet's subscriptions")
        time.sleep(1.0)
        cls.stamps = []
        base = rospy.Time.now()
        for k, centre in enumerate(TRUE_CENTRES):
            stamp = base + rospy.Duration(0.1 * k)
            claimed = (centre[0] + (DISPLACED_BY if k == DISPLACED else 0.0),) + centre[1:]
            cls.tf_pub.sendTransform(transform("map", CAMERA_FRAME, stamp, claimed))
            time.sleep(0.1)
            cls.cloud_pub.publish(wall_cloud(stamp, WALL_X - centre[0]))
            cls.stamps.append(stamp)
            time.sleep(0.2)
        # No TF sample after the last cloud's: a cloud is inserted as soon as TF has its own stamp
        # (a tolerance past it, as tf2's MessageFilter::setTolerance gives, would hold the last
        # clouds of a bag forever).

    @classmethod
    def on_diagnostics(cls, msg):
        found = nodelet_diagnostics(msg)
        if "octomap" in found:
            cls.diag = found["octomap"]

    @classmethod
    def on_centres(cls, msg):
        cls.centres = np.array(list(point_cloud2.read_points(msg, ("x", "y", "z"))), np.float64).reshape(-1, 3)

    def count(self, key):
        return int(self.diag.get(key, "0"))

    def wall_layers(self):
        """Occupied voxels in the true wall's layer, in the doubled wall's, and elsewhere."""
        x = self.centres[:, 0]
        true_wall = np.abs(x - WALL_X) < 0.01
        doubled = np.abs(x - (WALL_X + DISPLACED_BY)) < 0.01
        return int(true_wall.sum()), int(doubled.sum()), int((~true_wall & ~doubled).sum())

    def correction(self, frame, stamps, poses):
        msg = MapCorrection()
        msg.header.stamp, msg.header.frame_id = rospy.Time.now(), frame
        msg.kind, msg.segment = "loop", 0
        msg.keyframe_stamps, msg.poses = stamps, poses
        return msg

    def test_1_the_displaced_keyframe_doubles_the_wall(self):
        wait_for(lambda: self.count("clouds inserted") == len(TRUE_CENTRES), 60,
                 "%d clouds inserted (diagnostics: %s)" % (len(TRUE_CENTRES), self.diag))
        wait_for(lambda: self.centres is not None and self.wall_layers()[1] > 0, 30,
                 "the map with the doubled wall")
        time.sleep(2.0)  # publish periods: the last cloud is in the map published
        type(self).before = self.centres
        true_wall, doubled, other = self.wall_layers()
        rospy.loginfo("before the correction: %d occupied voxels (true wall %d, doubled %d, other %d)",
                      len(self.centres), true_wall, doubled, other)
        self.assertGreater(true_wall, 500)
        self.assertGreater(doubled, 500)
        self.assertEqual(other, 0)
        self.assertEqual(self.count("corrections applied"), 0)

    def test_2_malformed_corrections_are_rejected_naming_the_field(self):
        good_stamp, good_pose = self.stamps[DISPLACED], pose(TRUE_CENTRES[DISPLACED])
        nan_pose = pose((float("nan"), 0.0, 0.8))
        half_q = pose(TRUE_CENTRES[DISPLACED], (0.0, 0.0, 0.0, 0.5))
        cases = [(self.correction("map", [good_stamp], []), "poses: 0 poses for 1 keyframe_stamps"),
                 (self.correction("map", [good_stamp], [nan_pose]), "poses[0].position"),
                 (self.correction("map", [good_stamp, self.stamps[0]], [good_pose, half_q]),
                  "poses[1].orientation"),
                 (self.correction("", [good_stamp], [good_pose]), "header.frame_id")]
        for n, (msg, field) in enumerate(cases, 1):
            self.correction_pub.publish(msg)
            wait_for(lambda: self.count("corrections rejected") >= n, 20,
                     "correction %d (%s) to be rejected: %s" % (n, field, self.diag))
            self.assertIn(field, self.diag.get("last problem", ""), self.diag)
        self.assertEqual(self.count("corrections rejected"), len(cases))
        self.assertEqual(self.count("corrections applied"), 0)
        self.assertEqual(self.count("keyframes re-posed"), 0)
        self.assertEqual(self.count("errors caught"), 0, self.diag)
        self.assertTrue(rosnode.rosnode_ping("/carve_manager", max_count=1), "the manager died")

    def test_3_the_correction_rebuilds_one_wall_where_the_true_poses_put_it(self):
        rebuilds = self.count("rebuilds")
        never_seen = self.stamps[0] - rospy.Duration(100.0)  # e.g. before this nodelet started
        self.correction_pub.publish(self.correction(
            "map", [never_seen, self.stamps[DISPLACED]], [pose((0, 0, 0)), pose(TRUE_CENTRES[DISPLACED])]))
        wait_for(lambda: self.count("corrections applied") == 1 and self.count("rebuilds") > rebuilds and
                 self.diag.get("rebuild running") == "no", 60, "the correction and its rebuild: %s" % self.diag)
        wait_for(lambda: self.wall_layers()[1] == 0, 30, "a map without the doubled wall")
        time.sleep(2.0)
        type(self).after = self.centres
        true_wall, doubled, other = self.wall_layers()
        rospy.loginfo("after the correction: %d occupied voxels (true wall %d, doubled %d, other %d); "
                      "diagnostics %s", len(self.centres), true_wall, doubled, other, self.diag)
        self.assertLess(len(self.centres), len(self.before))
        self.assertEqual(doubled, 0)
        self.assertEqual(other, 0)
        self.assertGreater(true_wall, 500)
        # The true wall now also holds what the displaced keyframe saw of it.
        before_true = np.abs(self.before[:, 0] - WALL_X) < 0.01
        self.assertGreaterEqual(true_wall, int(before_true.sum()))
        self.assertEqual(self.count("keyframes re-posed"), 1)
        self.assertEqual(self.count("correction stamps ignored (not in the map)"), 1)
        self.assertGreater(float(self.diag.get("last rebuild (s)", "0")), 0.0)
        self.assertEqual(self.count("errors caught"), 0, self.diag)

    def test_4_a_correction_in_another_frame_goes_through_tf(self):
        """odom is map shifted by DISPLACED_BY along x: the true pose given in odom lands where
        it belongs in the map (ignoring TF would put that keyframe's wall DISPLACED_BY short)."""
        rebuilds = self.count("rebuilds")
        true_in_odom = (TRUE_CENTRES[DISPLACED][0] - DISPLACED_BY,) + TRUE_CENTRES[DISPLACED][1:]
        self.correction_pub.publish(self.correction("odom", [self.stamps[DISPLACED]], [pose(true_in_odom)]))
        wait_for(lambda: self.count("corrections applied") == 2 and self.count("rebuilds") > rebuilds and
                 self.diag.get("rebuild running") == "no", 60, "the odom correction's rebuild: %s" % self.diag)
        time.sleep(2.0)
        true_wall, doubled, other = self.wall_layers()
        self.assertEqual((doubled, other), (0, 0), "voxels off the true wall: %s" % self.diag)
        self.assertEqual(sorted(map(tuple, self.centres)), sorted(map(tuple, self.after)))
        self.assertEqual(self.count("keyframes re-posed"), 2)
        self.assertEqual(self.count("corrections rejected"), 4, self.diag)
        self.assertTrue(rosnode.rosnode_ping("/carve_manager", max_count=1), "the manager died")

    def test_5_a_correction_before_its_cloud_is_applied_when_the_cloud_comes(self):
        """The loop closed while the newest keyframe's cloud still waited for TF: its corrected
        pose is held and used when the cloud arrives (its TF claims it displaced)."""
        centre = (0.6, -0.1, 0.8)
        stamp = rospy.Time.now()
        self.correction_pub.publish(self.correction("map", [stamp], [pose(centre)]))
        wait_for(lambda: self.count("corrections applied") == 3, 30, "the correction: %s" % self.diag)
        self.assertIn("1 held for clouds still to come", self.diag.get("last correction", ""), self.diag)
        claimed = (centre[0] + DISPLACED_BY,) + centre[1:]
        self.tf_pub.sendTransform(transform("map", CAMERA_FRAME, stamp, claimed))
        time.sleep(0.1)
        self.cloud_pub.publish(wall_cloud(stamp, WALL_X - centre[0]))
        wait_for(lambda: self.count("clouds inserted") == len(TRUE_CENTRES) + 1, 30,
                 "the late cloud inserted: %s" % self.diag)
        time.sleep(2.0)
        true_wall, doubled, other = self.wall_layers()
        self.assertEqual((doubled, other), (0, 0), "voxels off the true wall: %s" % self.diag)
        self.assertEqual(self.count("keyframes corrected on arrival"), 1, self.diag)
        self.assertEqual(self.count("errors caught"), 0, self.diag)

    def test_6_a_cloud_whose_tf_never_comes_is_rejected_after_tf_timeout_s(self):
        rejected, inserted = self.count("clouds rejected"), self.count("clouds inserted")
        cloud = wall_cloud(rospy.Time.now(), 1.0)
        cloud.header.frame_id = "camera_without_tf"
        started = time.time()
        self.cloud_pub.publish(cloud)
        wait_for(lambda: self.count("clouds rejected") == rejected + 1, 20,
                 "the cloud without TF to be rejected: %s" % self.diag)
        # ~tf_timeout_s is 0.5 s; diagnostics come once a second.
        self.assertLess(time.time() - started, 5.0)
        self.assertIn("camera_without_tf", self.diag.get("last problem", ""), self.diag)
        self.assertIn("not within tf_timeout_s", self.diag.get("last problem", ""), self.diag)
        self.assertEqual(self.count("clouds inserted"), inserted)
        self.assertEqual(self.count("waiting for TF (clouds, corrections)"), 0, self.diag)
        self.assertEqual(self.count("errors caught"), 0, self.diag)


if __name__ == "__main__":
    rospy.init_node("map_correction_test")
    rostest.rosrun("carve_ros", "map_correction", MapCorrectionTest)
