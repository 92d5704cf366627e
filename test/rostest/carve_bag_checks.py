#!/usr/bin/python3
"""Shared checks for the CarveNodelet rostests: collects the outputs while a bag plays."""
import math
import threading

import numpy as np
import rospy
import tf2_ros
from carve_ros.msg import Window
from nav_msgs.msg import Path
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image, PointCloud2


class OutputRecorder:
    """Subscribes to every CarveNodelet output and keeps what a test needs to check."""

    def __init__(self, ns=""):
        self.lock = threading.Lock()
        self.depth = {}   # stamp -> header, width, height, encoding
        self.info = {}    # stamp -> CameraInfo
        self.clouds = []  # (header, width, height, point_step, fields)
        self.poses = {}   # stamp (ns) -> (p, q)
        self.windows = []
        self.path_lengths = []
        self.path = {}    # the latest path (corrections included): stamp (ns) -> position
        self.first_arrival = {}
        rospy.Subscriber(ns + "depth", Image, self.on_depth, queue_size=50)
        rospy.Subscriber(ns + "depth/camera_info", CameraInfo, self.on_info, queue_size=50)
        rospy.Subscriber(ns + "points", PointCloud2, self.on_cloud, queue_size=50)
        rospy.Subscriber(ns + "pose", PoseStamped, self.on_pose, queue_size=100)
        rospy.Subscriber(ns + "path", Path, self.on_path, queue_size=10)
        rospy.Subscriber(ns + "window", Window, self.on_window, queue_size=20)
        self.tf_buffer = tf2_ros.Buffer(rospy.Duration(120))
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)

    def _arrived(self, topic):
        self.first_arrival.setdefault(topic, rospy.get_time())

    def on_depth(self, msg):
        with self.lock:
            self._arrived("depth")
            self.depth[msg.header.stamp.to_nsec()] = (msg.header, msg.width, msg.height, msg.encoding)

    def on_info(self, msg):
        with self.lock:
            self._arrived("camera_info")
            self.info[msg.header.stamp.to_nsec()] = msg

    def on_cloud(self, msg):
        with self.lock:
            self._arrived("points")
            self.clouds.append((msg.header, msg.width, msg.height, msg.point_step,
                                [(f.name, f.offset, f.datatype) for f in msg.fields], msg.is_dense))

    def on_pose(self, msg):
        with self.lock:
            self._arrived("pose")
            p, q = msg.pose.position, msg.pose.orientation
            self.poses[msg.header.stamp.to_nsec()] = ((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))

    def on_path(self, msg):
        with self.lock:
            self._arrived("path")
            self.path_lengths.append(len(msg.poses))
            self.path = {p.header.stamp.to_nsec(): (p.pose.position.x, p.pose.position.y,
                                                    p.pose.position.z) for p in msg.poses}

    def on_window(self, msg):
        with self.lock:
            self._arrived("window")
            self.windows.append(msg)


def pose_tuple(pose):
    """geometry_msgs/Pose -> (x, y, z, qx, qy, qz, qw)."""
    p, o = pose.position, pose.orientation
    return (p.x, p.y, p.z, o.x, o.y, o.z, o.w)


def nodelet_diagnostics(msg, octomap_key=lambda name: "octomap"):
    """DiagnosticArray -> {"carve" | octomap_key(name): {key: value}} for the nodelets' statuses
    (CarveNodelet's "<name>: pipeline", OctomapNodelet's "<name>: octomap")."""
    found = {}
    for s in msg.status:
        name = s.name.lstrip("/")
        if name.endswith(": pipeline"):
            key = "carve"
        elif name.endswith(": octomap"):
            key = octomap_key(name)
        else:
            continue
        found[key] = {kv.key: kv.value for kv in s.values}
    return found


def umeyama_sim3(src, dst):
    """Least-squares similarity dst ~ s R src + t (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    u, d, vt = np.linalg.svd(cov)
    s_fix = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s_fix[2, 2] = -1
    r = u @ s_fix @ vt
    var = (xs ** 2).sum() / len(src)
    s = np.trace(np.diag(d) @ s_fix) / var
    t = mu_d - s * r @ mu_s
    return s, r, t


def ate_rmse(estimated, ground_truth):
    """Sim(3)-aligned ATE RMSE between two (N,3) arrays of camera centres."""
    s, r, t = umeyama_sim3(estimated, ground_truth)
    aligned = (s * (r @ estimated.T)).T + t
    return float(np.sqrt(((aligned - ground_truth) ** 2).sum(1).mean()))


def check_camera_info(test, info):
    k, p = info.K, info.P
    test.assertEqual(info.distortion_model, "plumb_bob")
    test.assertGreater(k[0], 0)
    test.assertGreater(k[4], 0)
    test.assertEqual(k[8], 1.0)
    test.assertTrue(0 < k[2] < info.width and 0 < k[5] < info.height, "principal point outside")
    test.assertEqual((p[0], p[2], p[5], p[6], p[10]), (k[0], k[2], k[4], k[5], 1.0))
    test.assertTrue(all(math.isfinite(v) for v in k))
