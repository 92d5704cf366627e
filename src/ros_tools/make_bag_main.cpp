// carve_make_bag: writes a ROS 1 bag from any dataset reader (image, camera_info, ground-truth
// TF, optional depth), so every dataset can be replayed through the nodelets.
//   scripts/carve make-bag --dataset SPEC --out FILE.bag [options]

#include <cstdlib>
#include <iostream>
#include <string>

#include <cv_bridge/cv_bridge.h>
#include <ros/time.h>
#include <rosbag/bag.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_msgs/TFMessage.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/ros/conversions.h"

namespace {

struct Options {
  std::string dataset;
  std::string out;
  std::string image_topic = "/camera/rgb/image_raw";
  std::string info_topic = "/camera/rgb/camera_info";
  std::string depth_topic = "/camera/depth/image_raw";
  std::string camera_frame = "camera_rgb_optical_frame";
  std::string world_frame = "world";
  std::string gt_frame = "camera_gt";
  bool depth = true;
  double start_s = 1.0;  // stamps start here when the dataset's stamps are relative
};

void usage(std::ostream& out) {
  out << "usage: scripts/carve make-bag --dataset SPEC --out FILE.bag [--no-depth]\n"
         "         [--image-topic T] [--info-topic T] [--depth-topic T] [--camera-frame F]\n"
         "         [--world-frame F] [--gt-frame F]\n"
         "  SPEC: sim[:options] | 7scenes:DIR | tum:DIR | images:DIR (see README)\n"
         "  Writes image (rgb8), camera_info, depth (16UC1 mm, when the dataset has it) and the\n"
         "  ground-truth transform world -> gt-frame on /tf (when the dataset has poses).\n";
}

bool parse(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&](std::string& target) {
      if (i + 1 >= argc) throw carve::Error("option " + arg + " needs a value");
      target = argv[++i];
    };
    if (arg == "--dataset")
      value(o.dataset);
    else if (arg == "--out")
      value(o.out);
    else if (arg == "--image-topic")
      value(o.image_topic);
    else if (arg == "--info-topic")
      value(o.info_topic);
    else if (arg == "--depth-topic")
      value(o.depth_topic);
    else if (arg == "--camera-frame")
      value(o.camera_frame);
    else if (arg == "--world-frame")
      value(o.world_frame);
    else if (arg == "--gt-frame")
      value(o.gt_frame);
    else if (arg == "--no-depth")
      o.depth = false;
    else if (arg == "-h" || arg == "--help") {
      usage(std::cout);
      std::exit(0);
    } else {
      std::cerr << "make-bag: unknown option '" << arg << "'\n";
      return false;
    }
  }
  if (o.dataset.empty() || o.out.empty()) {
    std::cerr << "make-bag: --dataset and --out are required\n";
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    if (!parse(argc, argv, options)) {
      usage(std::cerr);
      return 2;
    }
    ros::Time::init();
    const auto dataset = carve::dataset::openDataset(options.dataset);
    rosbag::Bag bag(options.out, rosbag::bagmode::Write);
    std::size_t with_depth = 0, with_pose = 0;
    for (std::size_t i = 0; i < dataset->size(); ++i) {
      const carve::Frame frame = dataset->frame(i);
      ros::Time stamp;
      stamp.fromNSec(static_cast<std::uint64_t>(frame.stamp_ns) +
                     static_cast<std::uint64_t>(options.start_s * 1e9));
      std_msgs::Header header;
      header.stamp = stamp;
      header.seq = static_cast<std::uint32_t>(i);
      header.frame_id = options.camera_frame;

      cv_bridge::CvImage rgb(header, sensor_msgs::image_encodings::RGB8, frame.rgb);
      bag.write(options.image_topic, stamp, rgb.toImageMsg());
      if (frame.ground_truth.camera) {
        bag.write(options.info_topic, stamp,
                  carve_ros::toCameraInfo(*frame.ground_truth.camera, header));
      }
      if (options.depth && !frame.ground_truth.depth_m.empty()) {
        cv::Mat mm;
        cv::Mat depth = frame.ground_truth.depth_m.clone();
        cv::patchNaNs(depth, 0.0);
        depth.convertTo(mm, CV_16UC1, 1000.0);
        bag.write(
            options.depth_topic, stamp,
            cv_bridge::CvImage(header, sensor_msgs::image_encodings::TYPE_16UC1, mm).toImageMsg());
        ++with_depth;
      }
      if (frame.ground_truth.T_W_C) {
        std_msgs::Header tf_header = header;
        tf_header.frame_id = options.world_frame;
        tf2_msgs::TFMessage tf;
        tf.transforms.push_back(
            carve_ros::toTransform(*frame.ground_truth.T_W_C, tf_header, options.gt_frame));
        bag.write("/tf", stamp, tf);
        ++with_pose;
      }
      if ((i + 1) % 50 == 0 || i + 1 == dataset->size()) {
        std::cerr << "\rmake-bag: " << (i + 1) << "/" << dataset->size() << " frames" << std::flush;
      }
    }
    bag.close();
    std::cerr << "\nmake-bag: wrote " << options.out << " from " << dataset->description() << ": "
              << dataset->size() << " images on " << options.image_topic << ", " << with_depth
              << " depth, " << with_pose << " ground-truth poses (" << options.world_frame << " -> "
              << options.gt_frame << ")\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "make-bag: error: " << e.what() << "\n";
    return 1;
  }
}
