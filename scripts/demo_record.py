#!/usr/bin/python3
"""Records what the nodelets publish during scripts/demo: the estimated trajectory (pose topic),
the ground truth from TF (world -> camera_gt), window summaries and the map (~save_map), then
writes TUM files and a JSON summary. Exits when the stream has been quiet for --idle seconds."""
import argparse
import json
import time

import rospy
import tf2_ros
from carve_ros.msg import Window
from carve_ros.srv import SaveMap
from geometry_msgs.msg import PoseStamped


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", required=True)
    parser.add_argument("--idle", type=float, default=8.0)
    parser.add_argument("--timeout", type=float, default=600.0)
    parser.add_argument("--gt-world", default="world")
    parser.add_argument("--gt-camera", default="camera_gt")
    args = parser.parse_args(rospy.myargv()[1:])
    rospy.init_node("carve_demo_recorder")

    poses, windows = [], []
    last = [time.time()]
    tf_buffer = tf2_ros.Buffer(rospy.Duration(600))
    tf2_ros.TransformListener(tf_buffer)

    def on_pose(msg):
        poses.append(msg)
        last[0] = time.time()

    def on_window(msg):
        windows.append(msg)
        last[0] = time.time()

    rospy.Subscriber("pose", PoseStamped, on_pose, queue_size=1000)
    rospy.Subscriber("window", Window, on_window, queue_size=100)
    start = time.time()
    while not rospy.is_shutdown() and time.time() - start < args.timeout:
        if windows and time.time() - last[0] > args.idle:
            break
        time.sleep(0.2)

    def tum(stamp, p, q):
        return "%.9f %.6f %.6f %.6f %.6f %.6f %.6f %.6f\n" % (stamp, p.x, p.y, p.z, q.x, q.y, q.z, q.w)

    with open(args.out + "/trajectory.tum", "w") as est, open(args.out + "/groundtruth.tum", "w") as gt:
        for msg in poses:
            est.write(tum(msg.header.stamp.to_sec(), msg.pose.position, msg.pose.orientation))
            try:
                t = tf_buffer.lookup_transform(args.gt_world, args.gt_camera, msg.header.stamp,
                                               rospy.Duration(0.5)).transform
                gt.write(tum(msg.header.stamp.to_sec(), t.translation, t.rotation))
            except tf2_ros.TransformException:
                pass
    saved = {"success": False, "message": "octomap nodelet not running"}
    try:
        rospy.wait_for_service("/octomap/save_map", 5.0)
        response = rospy.ServiceProxy("/octomap/save_map", SaveMap)(args.out + "/map.bt")
        saved = {"success": response.success, "message": response.message}
    except (rospy.ROSException, rospy.ServiceException) as e:
        saved["message"] = str(e)
    summary = {
        "frames_published": len(poses),
        "windows": len(windows),
        "windows_rejected": sum(1 for w in windows if w.rejected),
        "engine": windows[0].engine if windows else "",
        "scale_mode": windows[-1].scale_mode if windows else "",
        "map": saved,
    }
    with open(args.out + "/nodelets.json", "w") as f:
        json.dump(summary, f, indent=2)


if __name__ == "__main__":
    main()
