#!/usr/bin/python3
"""make-bag's camera options read back with rosbag: compressed colour, camera_info with the lens
distortion (colour and depth), a synthetic IMU with its mount on /tf_static, on a distorted and
tilted built-in scene; and the default bag unchanged (raw rgb8, plumb_bob D = 0, no IMU).

usage: make_bag_check.py CARVE_SCRIPT OUT_DIR   (exits 1 at the first failed check)
"""
import math
import os
import subprocess
import sys

import numpy as np
import rosbag

carve, out = sys.argv[1], sys.argv[2]
passed = 0


def check(condition, message):
    global passed
    if not condition:
        print("FAIL: " + message)
        sys.exit(1)
    passed += 1


def make_bag(name, spec, *args):
    path = "%s/%s.bag" % (out, name)
    subprocess.run([carve, "make-bag", "--dataset", spec, "--out", path] + list(args), check=True,
                   stderr=subprocess.DEVNULL)
    return rosbag.Bag(path)


def quaternion_matrix(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def transform(t):
    T = np.eye(4)
    T[:3, :3] = quaternion_matrix(t.rotation)
    T[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
    return T


def angle_deg(a, b):
    return math.degrees(math.acos(min(1.0, np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b))))


# 1. Defaults are unchanged: raw rgb8, plumb_bob with D = 0, no IMU, no depth camera_info.
bag = make_bag("plain", "sim:frames=6,width=80,height=60")
topics = bag.get_type_and_topic_info().topics
check(set(topics) == {"/camera/rgb/image_raw", "/camera/rgb/camera_info",
                      "/camera/depth/image_raw", "/tf"}, "default topics: %s" % sorted(topics))
_, info, _ = next(bag.read_messages(["/camera/rgb/camera_info"]))
check(info.distortion_model == "plumb_bob" and list(info.D) == [0.0] * 5,
      "default camera_info D: %s %s" % (info.distortion_model, info.D))
_, image, _ = next(bag.read_messages(["/camera/rgb/image_raw"]))
check(image.encoding == "rgb8" and image.width == 80, "default image: %s" % image.encoding)

# 2. A distorted, tilted sim with compressed colour, depth + camera_info and an IMU.
spec = "sim:frames=45,width=160,height=120,distortion=plumb_bob,tilt_deg=15"
bag = make_bag("camera", spec, "--compressed", "--imu", "--imu-noise", "0.02", "--imu-seed", "3")
topics = bag.get_type_and_topic_info().topics
expected = {"/camera/rgb/image_raw/compressed": 45, "/camera/rgb/camera_info": 45,
            "/camera/depth/image_raw": 45, "/camera/depth/camera_info": 45, "/tf": 45,
            "/tf_static": 1, "/camera/imu": 294}
for topic, count in expected.items():
    check(topic in topics and topics[topic].message_count == count,
          "%s: expected %d messages, got %s" % (topic, count,
                                                topics[topic].message_count if topic in topics
                                                else "none"))
check("/camera/rgb/image_raw" not in topics, "raw colour written beside the compressed one")

for _, msg, _ in bag.read_messages(["/camera/rgb/image_raw/compressed"]):
    check(msg.format == "rgb8; jpeg compressed bgr8", "compressed format '%s'" % msg.format)
    check(bytes(msg.data[:3]) == b"\xff\xd8\xff" and len(msg.data) > 1000, "not a JPEG")
    break
png = make_bag("png", "sim:frames=2,width=80,height=60", "--compressed", "png")
_, msg, _ = next(png.read_messages(["/camera/rgb/image_raw/compressed"]))
check(msg.format == "rgb8; png compressed bgr8" and bytes(msg.data[:4]) == b"\x89PNG",
      "png: format '%s'" % msg.format)

infos = {}
for topic in ["/camera/rgb/camera_info", "/camera/depth/camera_info"]:
    _, info, _ = next(bag.read_messages([topic]))
    infos[topic] = info
    check(info.distortion_model == "plumb_bob", "%s model %s" % (topic, info.distortion_model))
    check(np.allclose(info.D, [-0.25, 0.08, 0, 0, 0]), "%s D %s" % (topic, info.D))
    f = 80.0 / math.tan(math.radians(30.0))
    K = np.array(info.K).reshape(3, 3)
    check(np.allclose(K, [[f, 0, 79.5], [0, f, 59.5], [0, 0, 1]]), "%s K %s" % (topic, K))
    P = np.array(info.P).reshape(3, 4)
    check(np.allclose(P[:, :3], K) and np.allclose(P[:, 3], 0), "%s P != [K|0]" % topic)
    check(np.allclose(np.array(info.R).reshape(3, 3), np.eye(3)), "%s R != I" % topic)
_, depth, _ = next(bag.read_messages(["/camera/depth/image_raw"]))
depth_info = infos["/camera/depth/camera_info"]
check(depth_info.header.frame_id == depth.header.frame_id and
      depth_info.header.stamp == depth.header.stamp and
      (depth_info.width, depth_info.height) == (depth.width, depth.height),
      "depth camera_info does not describe the depth image")

# The IMU against the ground truth: world -> camera (/tf), camera -> imu (/tf_static).
_, static, _ = next(bag.read_messages(["/tf_static"]))
static_connection = [c for c in bag._get_connections(["/tf_static"])][0]
check(static_connection.header.get("latching") in ("1", b"1"), "/tf_static is not latched")
mount = static.transforms[0]
check(mount.header.frame_id == "camera_rgb_optical_frame" and
      mount.child_frame_id == "camera_imu_frame", "mount %s -> %s" % (mount.header.frame_id,
                                                                      mount.child_frame_id))
T_C_I = transform(mount.transform)
check(angle_deg(T_C_I[:3, 2], [0, -1, 0]) < 1e-6, "the IMU's z is not the optical -y")
T_W_I = {}
for _, tf, _ in bag.read_messages(["/tf"]):
    T_W_I[tf.transforms[0].header.stamp.to_nsec()] = transform(tf.transforms[0].transform) @ T_C_I
stamps = sorted(T_W_I)
up = np.array([0.0, 0.0, 9.81])
magnitudes, magnitude_errors, gravity_angles, force_angles, tilts = [], [], [], [], []
for _, imu, _ in bag.read_messages(["/camera/imu"]):
    check(imu.header.frame_id == "camera_imu_frame", "imu frame %s" % imu.header.frame_id)
    check(imu.orientation_covariance[0] == -1.0, "orientation_covariance[0] != -1")
    f = np.array([imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z])
    magnitudes.append(np.linalg.norm(f))
    t = imu.header.stamp.to_nsec()
    k = min(range(len(stamps)), key=lambda i: abs(stamps[i] - t))
    if abs(stamps[k] - t) > 1000 or k == 0 or k == len(stamps) - 1:
        continue  # only where a frame's pose is at the IMU's stamp
    R = T_W_I[stamps[k]][:3, :3]
    gravity_angles.append(angle_deg(f, R.T @ up))
    # The path's acceleration from the poses around (second differences, 30 fps).
    p = [T_W_I[stamps[k + d]][:3, 3] for d in (-1, 0, 1)]
    dt = 1e-9 * (stamps[k + 1] - stamps[k])
    a = (p[2] - 2 * p[1] + p[0]) / (dt * dt)
    force_angles.append(angle_deg(f, R.T @ (a + up)))
    magnitude_errors.append(abs(np.linalg.norm(f) - np.linalg.norm(a + up)))
    camera_z = (T_W_I[stamps[k]] @ np.linalg.inv(T_C_I))[:3, 2]
    tilts.append(math.degrees(math.asin(-camera_z[2])))
print("IMU: |f| mean %.4f m/s^2 (the height bob is in it), at most %.4f off |a + g|; vs gravity alone max %.3f deg, vs gravity + path acceleration "
      "max %.3f deg (%d samples at frame stamps); optical axis %.1f..%.1f deg below horizontal"
      % (np.mean(magnitudes), max(magnitude_errors), max(gravity_angles), max(force_angles), len(force_angles),
         min(tilts), max(tilts)))
check(abs(np.mean(magnitudes) - 9.81) < 0.25, "mean |f| %.4f" % np.mean(magnitudes))
check(max(magnitude_errors) < 0.1, "|f| vs |a + g| off by %.4f" % max(magnitude_errors))
check(len(force_angles) >= 10, "only %d IMU samples at frame stamps" % len(force_angles))
check(max(force_angles) < 1.0, "IMU vs ground truth %.3f deg" % max(force_angles))
check(max(gravity_angles) < 3.0, "IMU vs gravity alone %.3f deg" % max(gravity_angles))
check(min(tilts) > 15.0, "the tilted camera looks %.1f deg down" % min(tilts))

# 3. Bad requests: --imu without poses (an image folder) fails and leaves no bag behind; an
# unknown compression is named.
subprocess.run([carve, "render-sim", "--out", out + "/frames", "--options",
                "frames=3,width=40,height=30"], check=True, stdout=subprocess.DEVNULL,
               stderr=subprocess.DEVNULL)
result = subprocess.run([carve, "make-bag", "--dataset", "images:" + out + "/frames/rgb", "--out",
                         out + "/bad.bag", "--imu"], stderr=subprocess.PIPE, text=True)
check(result.returncode != 0 and "--imu needs ground-truth poses" in result.stderr,
      "--imu without poses: %d %s" % (result.returncode, result.stderr[-200:]))
check(not os.path.exists(out + "/bad.bag"), "a failed make-bag left its bag behind")
result = subprocess.run([carve, "make-bag", "--dataset", "sim:frames=3,width=40,height=30",
                         "--out", out + "/bad.bag", "--compressed", "gif"],
                        stderr=subprocess.PIPE, text=True)
check(result.returncode != 0 and "jpeg or png" in result.stderr, "--compressed gif accepted")
print("make-bag camera options: %d checks passed, 0 failed" % passed)
