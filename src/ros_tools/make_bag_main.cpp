// carve_make_bag: writes a ROS 1 bag from any dataset reader (image or compressed image,
// camera_info with the lens distortion, ground-truth TF, optional depth and its camera_info, a
// synthetic IMU), so every dataset can be replayed through the nodelets.
//   scripts/carve make-bag --dataset SPEC --out FILE.bag [options]

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <cv_bridge/cv_bridge.h>
#include <ros/time.h>
#include <rosbag/bag.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_msgs/TFMessage.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/geometry/lens_distortion.h"
#include "carve_ros/core/sim/imu_synthesiser.h"
#include "carve_ros/core/sim/sim_dataset.h"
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
  std::string depth_info_topic = "/camera/depth/camera_info";
  bool depth = true;
  bool depth_info = false;  // also written whenever the dataset's camera has a distortion
  std::string compressed;   // "", "jpeg" or "png": colour as CompressedImage on <image>/compressed
  int jpeg_quality = 90;
  bool imu = false;
  std::string imu_topic = "/camera/imu";
  std::string imu_frame = "camera_imu_frame";
  double imu_rate_hz = 200.0;
  double imu_noise_mps2 = 0.02;
  bool imu_motion = true;
  std::uint32_t imu_seed = 0;
  double start_s = 1.0;  // relative stamps start here (see bagStamp)
};

void usage(std::ostream& out) {
  out << "usage: scripts/carve make-bag --dataset SPEC --out FILE.bag [--no-depth]\n"
         "         [--image-topic T] [--info-topic T] [--depth-topic T] [--camera-frame F]\n"
         "         [--world-frame F] [--gt-frame F] [--compressed [jpeg|png]] [--jpeg-quality N]\n"
         "         [--depth-info] [--depth-info-topic T] [--imu] [--imu-topic T]\n"
         "         [--imu-frame F] [--imu-rate HZ] [--imu-noise MPS2] [--imu-seed N]\n"
         "         [--imu-gravity-only]\n"
         "  SPEC: sim[:options] | 7scenes:DIR | tum:DIR | images:DIR (see README); the built-in\n"
         "  scene takes distortion=plumb_bob|equidistant, k1.., tilt_deg, roll_deg.\n"
         "  Writes image (rgb8), camera_info, depth (16UC1 mm, when the dataset has it) and the\n"
         "  ground-truth transform world -> gt-frame on /tf (when the dataset has poses).\n"
         "  camera_info: K, R = I, P = [K|0] (monocular, unrectified) and the lens's\n"
         "    distortion_model and D when the dataset has one (the built-in scene with\n"
         "    distortion=...), else plumb_bob with D = 0.\n"
         "  --compressed [jpeg|png]: colour as sensor_msgs/CompressedImage on "
         "<image-topic>/compressed\n"
         "    (format \"rgb8; jpeg compressed bgr8\", as image_transport's plugin) instead of the\n"
         "    raw image; JPEG quality --jpeg-quality (default 90).\n"
         "  --depth-info: also write the depth image's camera_info on --depth-info-topic (default\n"
         "    /camera/depth/camera_info; the colour camera's: depth is registered to colour); on\n"
         "    by itself when the camera has a distortion, so depth can be rectified too.\n"
         "  --imu: sensor_msgs/Imu on --imu-topic (default /camera/imu), frame --imu-frame "
         "(default\n"
         "    camera_imu_frame), at --imu-rate Hz (default 200): the specific force an "
         "accelerometer\n"
         "    on the ground-truth path reads (+9.81 m/s^2 along world +z at rest, plus the path's\n"
         "    acceleration, plus N(0, --imu-noise^2) per axis, default 0.02, seed --imu-seed) and\n"
         "    the angular velocity; orientation unknown (orientation_covariance[0] = -1). The\n"
         "    mount camera-frame -> imu-frame goes on /tf_static (body axes: x = optical z, y =\n"
         "    -optical x, z = -optical y; 3 cm right, 1 cm behind). Needs poses and a z-up world\n"
         "    (the built-in scene's; 7-Scenes / TUM worlds are not gravity-aligned).\n"
         "    --imu-gravity-only leaves the path's acceleration out (the orbit's centripetal\n"
         "    acceleration alone tilts the mean reading by ~1 degree).\n";
}

double number(const std::string& option, const std::string& text) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(value)) {
    throw carve::Error(option + ": expected a number, got '" + text + "'");
  }
  return value;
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
    else if (arg == "--depth-info")
      o.depth_info = true;
    else if (arg == "--depth-info-topic")
      value(o.depth_info_topic);
    else if (arg == "--compressed") {
      o.compressed = "jpeg";
      if (i + 1 < argc && argv[i + 1][0] != '-') value(o.compressed);
      if (o.compressed != "jpeg" && o.compressed != "png") {
        throw carve::Error("--compressed: expected jpeg or png, got '" + o.compressed + "'");
      }
    } else if (arg == "--jpeg-quality") {
      std::string text;
      value(text);
      o.jpeg_quality = static_cast<int>(number(arg, text));
      if (o.jpeg_quality < 1 || o.jpeg_quality > 100 || o.jpeg_quality != number(arg, text)) {
        throw carve::Error("--jpeg-quality: expected an integer in [1, 100], got '" + text + "'");
      }
    } else if (arg == "--imu")
      o.imu = true;
    else if (arg == "--imu-gravity-only")
      o.imu_motion = false;
    else if (arg == "--imu-topic")
      value(o.imu_topic);
    else if (arg == "--imu-frame")
      value(o.imu_frame);
    else if (arg == "--imu-rate") {
      std::string text;
      value(text);
      o.imu_rate_hz = number(arg, text);
    } else if (arg == "--imu-noise") {
      std::string text;
      value(text);
      o.imu_noise_mps2 = number(arg, text);
    } else if (arg == "--imu-seed") {
      std::string text;
      value(text);
      const double seed = number(arg, text);
      if (seed < 0 || seed > 4294967295.0 || seed != std::floor(seed)) {
        throw carve::Error("--imu-seed: expected an integer in [0, 2^32), got '" + text + "'");
      }
      o.imu_seed = static_cast<std::uint32_t>(seed);
    } else if (arg == "-h" || arg == "--help") {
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

// The lens of the dataset's images: the built-in scene says (sim::SimDataset::distortion());
// other readers give undistorted or unknown-distortion images. A sliced built-in scene
// ("frames=A:B", "stride") hides its lens behind the slice: refuse it rather than write D = 0.
std::optional<carve::geometry::LensDistortion> datasetDistortion(
    const carve::dataset::Dataset& dataset, const std::string& spec) {
  if (const auto* sim = dynamic_cast<const carve::sim::SimDataset*>(&dataset)) {
    return sim->distortion();
  }
  const bool sim_spec = spec == "sim" || spec.rfind("sim:", 0) == 0;
  if (sim_spec && spec.find("distortion=") != std::string::npos &&
      spec.find("distortion=none") == std::string::npos) {
    throw carve::Error("dataset '" + spec +
                       "': a sliced built-in scene hides its lens distortion from camera_info; "
                       "use frames=N (a count) without stride");
  }
  return std::nullopt;
}

sensor_msgs::CameraInfoPtr cameraInfo(
    const carve::geometry::PinholeCamera& camera,
    const std::optional<carve::geometry::LensDistortion>& distortion,
    const std_msgs::Header& header) {
  // K, R = I, P = [K|0]: a monocular camera before rectification (image_proc computes the
  // rectified camera from K, D and P).
  auto info = carve_ros::toCameraInfo(camera, header);
  if (distortion) {
    info->distortion_model = carve::geometry::LensDistortion::modelName(distortion->model);
    info->D = distortion->coefficients;
  }
  return info;
}

sensor_msgs::CompressedImagePtr compress(const cv::Mat& rgb, const Options& options,
                                         const std_msgs::Header& header) {
  // As image_transport's compressed plugin: rgb8 is encoded as bgr8, the format names both.
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  auto msg = boost::make_shared<sensor_msgs::CompressedImage>();
  msg->header = header;
  std::vector<int> params;
  if (options.compressed == "jpeg") {
    params = {cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality};
    msg->format = "rgb8; jpeg compressed bgr8";
  } else {
    params = {cv::IMWRITE_PNG_COMPRESSION, 3};
    msg->format = "rgb8; png compressed bgr8";
  }
  if (!cv::imencode(options.compressed == "jpeg" ? ".jpg" : ".png", bgr, msg->data, params)) {
    throw carve::Error("make-bag: OpenCV could not encode a " + options.compressed + " image");
  }
  return msg;
}

ros::Time bagStamp(std::int64_t stamp_ns, const Options& options) {
  // Relative stamps (the built-in scene, 7-Scenes: seconds from the first frame) start at
  // start_s, since ROS time 0 means "unset"; absolute ones (a bag, TUM: after 2001) are kept, so
  // a bag re-written by make-bag keeps its frames' stamps.
  constexpr std::int64_t kAbsoluteFromNs = 1'000'000'000'000'000'000;  // 1e9 s
  ros::Time stamp;
  stamp.fromNSec(
      static_cast<std::uint64_t>(stamp_ns) +
      (stamp_ns >= kAbsoluteFromNs ? 0 : static_cast<std::uint64_t>(options.start_s * 1e9)));
  return stamp;
}

// The synthetic IMU along the ground-truth poses, and its mount on /tf_static.
std::size_t writeImu(rosbag::Bag& bag, const std::vector<carve::sim::StampedPose>& poses,
                     const Options& options) {
  carve::sim::ImuSynthesiser::Config config;
  config.rate_hz = options.imu_rate_hz;
  config.accel_noise_mps2 = options.imu_noise_mps2;
  config.seed = options.imu_seed;
  config.include_motion = options.imu_motion;
  const carve::sim::ImuSynthesiser imu(config);
  const auto samples = imu.synthesise(poses);

  std_msgs::Header mount_header;
  mount_header.stamp = bagStamp(poses.front().stamp_ns, options);
  mount_header.frame_id = options.camera_frame;
  tf2_msgs::TFMessage mount;
  mount.transforms.push_back(carve_ros::toTransform(config.T_C_I, mount_header, options.imu_frame));
  // Latched, as tf2_ros::StaticTransformBroadcaster publishes it: rosbag play re-advertises the
  // topic latched, so a listener that starts after the first message still gets the mount.
  auto latched = boost::make_shared<ros::M_string>();
  (*latched)["type"] = ros::message_traits::datatype(mount);
  (*latched)["md5sum"] = ros::message_traits::md5sum(mount);
  (*latched)["message_definition"] = ros::message_traits::definition(mount);
  (*latched)["callerid"] = "/carve_make_bag";
  (*latched)["latching"] = "1";
  bag.write("/tf_static", mount_header.stamp, mount, latched);

  const double variance = options.imu_noise_mps2 * options.imu_noise_mps2;
  std::uint32_t seq = 0;
  for (const auto& sample : samples) {
    sensor_msgs::Imu msg;
    msg.header.stamp = bagStamp(sample.stamp_ns, options);
    msg.header.seq = seq++;
    msg.header.frame_id = options.imu_frame;
    msg.orientation.w = 1.0;
    msg.orientation_covariance[0] = -1.0;  // no orientation estimate (REP 145)
    msg.angular_velocity.x = sample.angular_velocity_I.x();
    msg.angular_velocity.y = sample.angular_velocity_I.y();
    msg.angular_velocity.z = sample.angular_velocity_I.z();
    msg.linear_acceleration.x = sample.linear_acceleration_I.x();
    msg.linear_acceleration.y = sample.linear_acceleration_I.y();
    msg.linear_acceleration.z = sample.linear_acceleration_I.z();
    for (int i = 0; i < 3; ++i) msg.linear_acceleration_covariance[4 * i] = variance;
    bag.write(options.imu_topic, msg.header.stamp, msg);
  }
  return samples.size();
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  bool writing = false;  // the bag is ours to remove on failure
  try {
    if (!parse(argc, argv, options)) {
      usage(std::cerr);
      return 2;
    }
    ros::Time::init();
    const auto dataset = carve::dataset::openDataset(options.dataset);
    const auto distortion = datasetDistortion(*dataset, options.dataset);
    const bool depth_info = options.depth_info || distortion.has_value();
    const std::string image_topic =
        options.compressed.empty() ? options.image_topic : options.image_topic + "/compressed";
    writing = true;
    rosbag::Bag bag(options.out, rosbag::bagmode::Write);
    std::size_t with_depth = 0, with_pose = 0, imu_samples = 0;
    std::vector<carve::sim::StampedPose> poses;
    for (std::size_t i = 0; i < dataset->size(); ++i) {
      const carve::Frame frame = dataset->frame(i);
      const ros::Time stamp = bagStamp(frame.stamp_ns, options);
      std_msgs::Header header;
      header.stamp = stamp;
      header.seq = static_cast<std::uint32_t>(i);
      header.frame_id = options.camera_frame;

      if (options.compressed.empty()) {
        cv_bridge::CvImage rgb(header, sensor_msgs::image_encodings::RGB8, frame.rgb);
        bag.write(image_topic, stamp, rgb.toImageMsg());
      } else {
        bag.write(image_topic, stamp, compress(frame.rgb, options, header));
      }
      if (frame.ground_truth.camera) {
        bag.write(options.info_topic, stamp,
                  cameraInfo(*frame.ground_truth.camera, distortion, header));
      }
      if (options.depth && !frame.ground_truth.depth_m.empty()) {
        cv::Mat mm;
        cv::Mat depth = frame.ground_truth.depth_m.clone();
        cv::patchNaNs(depth, 0.0);
        depth.convertTo(mm, CV_16UC1, 1000.0);
        bag.write(
            options.depth_topic, stamp,
            cv_bridge::CvImage(header, sensor_msgs::image_encodings::TYPE_16UC1, mm).toImageMsg());
        if (depth_info && frame.ground_truth.camera) {
          bag.write(options.depth_info_topic, stamp,
                    cameraInfo(*frame.ground_truth.camera, distortion, header));
        }
        ++with_depth;
      }
      if (frame.ground_truth.T_W_C) {
        std_msgs::Header tf_header = header;
        tf_header.frame_id = options.world_frame;
        tf2_msgs::TFMessage tf;
        tf.transforms.push_back(
            carve_ros::toTransform(*frame.ground_truth.T_W_C, tf_header, options.gt_frame));
        bag.write("/tf", stamp, tf);
        poses.push_back({frame.stamp_ns, *frame.ground_truth.T_W_C});
        ++with_pose;
      } else if (options.imu) {
        throw carve::Error("--imu needs ground-truth poses, but frame " + std::to_string(i) +
                           " of " + dataset->description() + " has none");
      }
      if ((i + 1) % 50 == 0 || i + 1 == dataset->size()) {
        std::cerr << "\rmake-bag: " << (i + 1) << "/" << dataset->size() << " frames" << std::flush;
      }
    }
    if (options.imu) imu_samples = writeImu(bag, poses, options);
    bag.close();
    std::cerr << "\nmake-bag: wrote " << options.out << " from " << dataset->description() << ": "
              << dataset->size() << " images on " << image_topic
              << (options.compressed.empty() ? "" : " (" + options.compressed + ")") << ", "
              << with_depth << " depth" << (depth_info ? " (+ camera_info)" : "") << ", "
              << with_pose << " ground-truth poses (" << options.world_frame << " -> "
              << options.gt_frame << ")"
              << (distortion ? std::string(", distortion ") +
                                   carve::geometry::LensDistortion::modelName(distortion->model)
                             : std::string())
              << (options.imu
                      ? ", " + std::to_string(imu_samples) + " IMU samples on " + options.imu_topic
                      : std::string())
              << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "make-bag: error: " << e.what() << "\n";
    if (writing) {
      std::error_code ignored;
      std::filesystem::remove(options.out, ignored);  // no half-written bag left behind
    }
    return 1;
  }
}
