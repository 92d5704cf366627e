#!/usr/bin/python3
"""Writes a copy of a camera bag with faults a real run meets, for the fault rostests:
  --dark A:B        colour frames A..B-1 black and their depth invalid (a covered lens)
  --depth-offset-ms metric depth stamped this far after its colour image (another driver clock)
  --tf-gap A:B      no /tf for frames A..B-1 (a stalled TF tree), restored afterwards
Frames are counted on the colour topic in bag order."""
import argparse

import rosbag
import rospy

COLOUR = "/camera/rgb/image_raw"
DEPTH = "/camera/depth/image_raw"


def span(text):
    a, b = text.split(":")
    return int(a), int(b)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("input")
    parser.add_argument("output")
    parser.add_argument("--dark", type=span)
    parser.add_argument("--depth-offset-ms", type=float, default=0.0)
    parser.add_argument("--tf-gap", type=span)
    args = parser.parse_args()

    stamps = []  # colour stamps in order: frame number of every other message by stamp
    with rosbag.Bag(args.input) as bag:
        for _, msg, _ in bag.read_messages(topics=[COLOUR]):
            stamps.append(msg.header.stamp)

    def frame_of(stamp):
        return min(range(len(stamps)), key=lambda i: abs((stamps[i] - stamp).to_sec()))

    def inside(window, stamp):
        return window is not None and window[0] <= frame_of(stamp) < window[1]

    offset = rospy.Duration.from_sec(args.depth_offset_ms * 1e-3)
    with rosbag.Bag(args.input) as bag, rosbag.Bag(args.output, "w") as out:
        for topic, msg, t in bag.read_messages():
            if topic == COLOUR and inside(args.dark, msg.header.stamp):
                msg.data = bytes(len(msg.data))
            elif topic == DEPTH:
                if inside(args.dark, msg.header.stamp):
                    msg.data = bytes(len(msg.data))  # 0 = invalid in 16UC1 and 32FC1 alike
                msg.header.stamp += offset
                t += offset
            elif topic == "/tf" and args.tf_gap is not None:
                msg.transforms = [x for x in msg.transforms if not inside(args.tf_gap, x.header.stamp)]
                if not msg.transforms:
                    continue
            out.write(topic, msg, t)


if __name__ == "__main__":
    main()
