#include "carve_ros/ros/conversions.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include <sensor_msgs/image_encodings.h>

#include "carve_ros/core/common/error.h"

namespace carve_ros {
namespace {

sensor_msgs::Image makeImage(const std::string& encoding, int width, int height, int channels,
                             int bytes_per_channel) {
  sensor_msgs::Image image;
  image.encoding = encoding;
  image.width = width;
  image.height = height;
  image.step = width * channels * bytes_per_channel;
  image.data.assign(image.step * height, 0);
  return image;
}

TEST(ConversionsTest, BgrAndRgbaBecomeRgb) {
  sensor_msgs::Image bgr = makeImage("bgr8", 2, 1, 3, 1);
  bgr.data = {10, 20, 30, 40, 50, 60};
  const cv::Mat rgb = toRgb(bgr);
  ASSERT_EQ(rgb.type(), CV_8UC3);
  EXPECT_EQ(rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(30, 20, 10));
  sensor_msgs::Image rgba = makeImage("rgba8", 1, 1, 4, 1);
  rgba.data = {1, 2, 3, 255};
  EXPECT_EQ(toRgb(rgba).at<cv::Vec3b>(0, 0), cv::Vec3b(1, 2, 3));
  sensor_msgs::Image mono16 = makeImage("mono16", 1, 1, 1, 2);
  mono16.data = {0x00, 0x80};  // little endian 0x8000 -> 128
  EXPECT_EQ(toRgb(mono16).at<cv::Vec3b>(0, 0), cv::Vec3b(128, 128, 128));
}

TEST(ConversionsTest, BadImagesNameTheProblem) {
  sensor_msgs::Image yuv = makeImage("yuv422", 2, 2, 2, 1);
  try {
    toRgb(yuv);
    FAIL() << "yuv422 accepted";
  } catch (const carve::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'yuv422' is not supported; valid: rgb8"),
              std::string::npos);
  }
  sensor_msgs::Image empty = makeImage("rgb8", 0, 0, 3, 1);
  EXPECT_THROW(toRgb(empty), carve::Error);
  sensor_msgs::Image short_data = makeImage("rgb8", 4, 4, 3, 1);
  short_data.data.resize(10);
  try {
    toRgb(short_data);
    FAIL() << "short data accepted";
  } catch (const carve::Error& e) {
    EXPECT_NE(std::string(e.what()).find("too small for 4x4 rgb8"), std::string::npos);
  }
}

TEST(ConversionsTest, DepthMillimetresBecomeMetresWithNanForZero) {
  sensor_msgs::Image mm = makeImage("16UC1", 2, 1, 1, 2);
  const std::uint16_t values[2] = {1500, 0};
  std::memcpy(mm.data.data(), values, sizeof(values));
  const cv::Mat depth = toDepthMetres(mm);
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 1.5f);
  EXPECT_TRUE(std::isnan(depth.at<float>(0, 1)));
  EXPECT_THROW(toDepthMetres(makeImage("rgb8", 1, 1, 3, 1)), carve::Error);
}

TEST(ConversionsTest, CameraInfoFollowsRep104Layout) {
  const carve::geometry::PinholeCamera camera{500.0, 510.0, 320.0, 240.0, 640, 480};
  std_msgs::Header header;
  header.frame_id = "cam";
  const auto info = toCameraInfo(camera, header);
  EXPECT_EQ(info->distortion_model, "plumb_bob");
  EXPECT_EQ(info->width, 640u);
  EXPECT_EQ(info->K[0], 500.0);
  EXPECT_EQ(info->K[4], 510.0);
  EXPECT_EQ(info->K[2], 320.0);
  EXPECT_EQ(info->P[0], 500.0);
  EXPECT_EQ(info->P[6], 240.0);
  EXPECT_EQ(info->P[10], 1.0);
  EXPECT_EQ(info->P[3], 0.0);
  EXPECT_EQ(info->R[4], 1.0);
  const auto back = fromCameraInfo(*info);
  EXPECT_EQ(back.fy, 510.0);
  EXPECT_EQ(back.height, 480);
}

TEST(ConversionsTest, OrganisedCloudHasPclXyzrgbLayoutAndUnprojectsDepth) {
  cv::Mat depth(2, 3, CV_32FC1, cv::Scalar(2.0f));
  depth.at<float>(1, 2) = std::numeric_limits<float>::quiet_NaN();
  cv::Mat rgb(2, 3, CV_8UC3, cv::Scalar(10, 20, 30));
  cv::Mat conf(2, 3, CV_32FC1, cv::Scalar(3.5f));
  const carve::geometry::PinholeCamera camera{2.0, 4.0, 1.0, 0.5, 3, 2};
  const auto cloud = toOrganisedCloud(depth, rgb, conf, camera, std_msgs::Header());
  EXPECT_EQ(cloud->height, 2u);
  EXPECT_EQ(cloud->width, 3u);
  EXPECT_EQ(cloud->point_step, 32u);
  EXPECT_FALSE(cloud->is_dense);
  ASSERT_EQ(cloud->fields.size(), 5u);
  EXPECT_EQ(cloud->fields[3].name, "rgb");
  EXPECT_EQ(cloud->fields[3].offset, 16u);
  auto point = [&](int v, int u) {
    return reinterpret_cast<const float*>(&cloud->data[v * cloud->row_step + u * 32]);
  };
  // Pixel (u=0, v=0): x = (0-1)/2*2 = -1, y = (0-0.5)/4*2 = -0.25, z = 2.
  EXPECT_FLOAT_EQ(point(0, 0)[0], -1.0f);
  EXPECT_FLOAT_EQ(point(0, 0)[1], -0.25f);
  EXPECT_FLOAT_EQ(point(0, 0)[2], 2.0f);
  EXPECT_FLOAT_EQ(point(0, 0)[5], 3.5f);
  EXPECT_TRUE(std::isnan(point(1, 2)[0]));
  std::uint32_t packed;
  std::memcpy(&packed, &cloud->data[16], 4);
  EXPECT_EQ(packed & 0xffffffu, (10u << 16) | (20u << 8) | 30u);
}

TEST(ConversionsTest, PoseRoundTrip) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translate(Eigen::Vector3d(1, 2, 3));
  T.rotate(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Isometry3d back = fromPose(toPose(T));
  EXPECT_TRUE(back.isApprox(T, 1e-12));
  std_msgs::Header header;
  header.frame_id = "map";
  const auto tf = toTransform(T, header, "cam");
  EXPECT_EQ(tf.child_frame_id, "cam");
  EXPECT_TRUE(fromTransform(tf.transform).isApprox(T, 1e-12));
}

}  // namespace
}  // namespace carve_ros
