#include "carve_ros/ros/conversions.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <cv_bridge/cv_bridge.h>
#include <pcl/point_types.h>
#include <pcl_conversions/pcl_conversions.h>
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

// The carve::Error message of f(), or "accepted". Anything else thrown fails the test.
template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const carve::Error& e) {
    return e.what();
  }
  return "accepted";
}

bool equal(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() &&
         cv::countNonZero(cv::Mat(a != b).reshape(1)) == 0;
}

TEST(ConversionsTest, BadImagesNameTheProblem) {
  sensor_msgs::Image yuv = makeImage("yuv422", 2, 2, 2, 1);
  EXPECT_NE(errorOf([&] { toRgb(yuv); }).find("'yuv422' is not supported; valid: rgb8"),
            std::string::npos);
  EXPECT_EQ(errorOf([&] { toRgb(makeImage("rgb8", 0, 0, 3, 1)); }),
            "image 'rgb8' 0x0: width and height must be > 0");
  sensor_msgs::Image short_data = makeImage("rgb8", 4, 4, 3, 1);
  short_data.data.resize(10);
  EXPECT_EQ(errorOf([&] { toRgb(short_data); }),
            "image 'rgb8' 4x4: data has 10 bytes < step*height 48 (step 12)");
  sensor_msgs::Image short_step = makeImage("rgb8", 640, 480, 3, 1);
  short_step.step = 1000;
  EXPECT_EQ(errorOf([&] { toRgb(short_step); }),
            "image 'rgb8' 640x480: step 1000 < width*bytes_per_pixel 1920");
}

// A driver whose buffer is padded: rows aligned to 16 bytes and 16 more bytes at the end. cv_bridge
// threw on this (data.size() != step * height) and took the nodelet manager down (review B1).
TEST(ConversionsTest, PaddedImageEqualsTheUnpaddedOne) {
  sensor_msgs::Image dense = makeImage("bgr8", 5, 3, 3, 1);
  for (std::size_t i = 0; i < dense.data.size(); ++i) dense.data[i] = static_cast<std::uint8_t>(i);
  sensor_msgs::Image padded = dense;
  padded.step = 16;
  padded.data.assign(16 * 3 + 16, 0xab);
  for (int v = 0; v < 3; ++v) {
    std::memcpy(&padded.data[v * 16], &dense.data[v * dense.step], dense.step);
  }
  const cv::Mat a = toRgb(dense);
  const cv::Mat b = toRgb(padded);
  ASSERT_EQ(b.type(), CV_8UC3);
  EXPECT_TRUE(equal(a, b));
  EXPECT_EQ(b.at<cv::Vec3b>(2, 4), cv::Vec3b(44, 43, 42));  // bgr -> rgb of bytes 42..44
  // Only longer-than-needed data, no row padding.
  sensor_msgs::Image longer = dense;
  longer.data.resize(dense.data.size() + 16, 0xcd);
  EXPECT_TRUE(equal(a, toRgb(longer)));
  // Depth too.
  sensor_msgs::Image depth = makeImage("32FC1", 2, 2, 1, 4);
  const float d[4] = {1.0f, 2.0f, 3.0f, 4.0f};
  std::memcpy(depth.data.data(), d, sizeof(d));
  sensor_msgs::Image depth_padded = depth;
  depth_padded.step = 12;
  depth_padded.data.assign(12 * 2 + 7, 0);
  std::memcpy(&depth_padded.data[0], &d[0], 8);
  std::memcpy(&depth_padded.data[12], &d[2], 8);
  const cv::Mat da = toDepthMetres(depth);
  const cv::Mat db = toDepthMetres(depth_padded);
  EXPECT_TRUE(equal(da, db));
  EXPECT_EQ(db.at<float>(1, 0), 3.0f);
}

// width * 4 wraps to 0 in uint32, so cv_bridge's own size check passed and it built a Mat over
// the empty data: a segfault (review B3). Now an error, before anything is allocated.
TEST(ConversionsTest, SizesThatWrapInUint32AreErrors) {
  sensor_msgs::Image wrap;
  wrap.encoding = "rgba8";
  wrap.width = 1u << 30;
  wrap.height = 1;
  wrap.step = 0;
  EXPECT_NE(errorOf([&] { toRgb(wrap); }).find("image 'rgba8' 1073741824x1: aspect ratio"),
            std::string::npos);
  wrap.encoding = "32FC1";
  EXPECT_NE(errorOf([&] { toDepthMetres(wrap); }).find("depth image '32FC1' 1073741824x1"),
            std::string::npos);
  sensor_msgs::Image step_wrap = makeImage("mono8", 4, 2, 1, 1);
  step_wrap.step = 1u << 31;  // step * height = 2^32 wraps to 0
  EXPECT_NE(errorOf([&] { toRgb(step_wrap); }).find("< step*height 4294967296"), std::string::npos);
}

// 2x20000 mono8 is 40 KB, but would become a 518 x 5.18 M crop (8 GB) in preprocessing: refused
// here from the header fields alone (the data is absent, so nothing could have been copied).
TEST(ConversionsTest, ElongatedImageIsRefusedFromItsFields) {
  sensor_msgs::Image tall;
  tall.encoding = "mono8";
  tall.width = 2;
  tall.height = 20000;
  tall.step = 2;
  EXPECT_EQ(errorOf([&] { toRgb(tall); }),
            "image 'mono8' 2x20000: aspect ratio 10000:1 is above the 8:1 limit");
  tall.data.resize(40000);
  EXPECT_NE(errorOf([&] { toRgb(tall); }).find("aspect ratio"), std::string::npos);
}

TEST(ConversionsTest, BigEndianSixteenBitGivesTheSamePixels) {
  const std::uint16_t values[3] = {1500, 0, 40000};
  for (const char* encoding : {"mono16", "16UC1"}) {
    sensor_msgs::Image le = makeImage(encoding, 3, 1, 1, 2);
    sensor_msgs::Image be = le;
    be.is_bigendian = 1;
    for (int i = 0; i < 3; ++i) {
      le.data[2 * i] = values[i] & 0xff;
      le.data[2 * i + 1] = values[i] >> 8;
      be.data[2 * i] = values[i] >> 8;
      be.data[2 * i + 1] = values[i] & 0xff;
    }
    const cv::Mat a = toDepthMetres(le);
    const cv::Mat b = toDepthMetres(be);
    EXPECT_FLOAT_EQ(b.at<float>(0, 0), 1.5f) << encoding;
    EXPECT_TRUE(std::isnan(b.at<float>(0, 1))) << encoding;
    EXPECT_FLOAT_EQ(b.at<float>(0, 2), 40.0f) << encoding;
    EXPECT_FLOAT_EQ(a.at<float>(0, 2), b.at<float>(0, 2)) << encoding;
  }
  sensor_msgs::Image be = makeImage("mono16", 1, 1, 1, 2);
  be.is_bigendian = 1;
  be.data = {0x80, 0x00};  // big endian 0x8000 -> 128
  EXPECT_EQ(toRgb(be).at<cv::Vec3b>(0, 0), cv::Vec3b(128, 128, 128));
  sensor_msgs::Image be_float = makeImage("32FC1", 1, 1, 1, 4);
  be_float.is_bigendian = 1;
  const float two = 2.0f;
  std::uint8_t bytes[4];
  std::memcpy(bytes, &two, 4);
  be_float.data = {bytes[3], bytes[2], bytes[1], bytes[0]};
  EXPECT_EQ(toDepthMetres(be_float).at<float>(0, 0), 2.0f);
}

TEST(ConversionsTest, DepthAcceptsOnlyDepthEncodings) {
  EXPECT_EQ(errorOf([&] { toDepthMetres(makeImage("rgb8", 1, 1, 3, 1)); }),
            "depth image encoding 'rgb8' is not supported; valid: mono16, 32FC1, 16UC1");
  EXPECT_NE(errorOf([&] { toRgb(makeImage("32FC1", 1, 1, 1, 4)); }).find("is not supported"),
            std::string::npos);
  sensor_msgs::Image zero = makeImage("16UC1", 0, 3, 1, 2);
  EXPECT_NE(errorOf([&] { toDepthMetres(zero); }).find("must be > 0"), std::string::npos);
}

TEST(ConversionsTest, InvalidMetricDepthBecomesNan) {
  sensor_msgs::Image m = makeImage("32FC1", 5, 1, 1, 4);
  const float values[5] = {2.5f, 0.0f, -1.0f, std::numeric_limits<float>::infinity(),
                           std::numeric_limits<float>::quiet_NaN()};
  std::memcpy(m.data.data(), values, sizeof(values));
  const cv::Mat depth = toDepthMetres(m);
  EXPECT_EQ(depth.at<float>(0, 0), 2.5f);
  for (int u = 1; u < 5; ++u) EXPECT_TRUE(std::isnan(depth.at<float>(0, u))) << u;
}

TEST(ConversionsTest, FloatImageRoundTripsAndRefusesOtherTypes) {
  cv::Mat depth(2, 3, CV_32FC1);
  for (int i = 0; i < 6; ++i) depth.at<float>(i / 3, i % 3) = 0.5f * i;
  std_msgs::Header header;
  header.frame_id = "cam";
  const auto msg = toFloatImage(depth, header);
  EXPECT_EQ(msg->encoding, "32FC1");
  EXPECT_EQ(msg->step, 12u);
  EXPECT_EQ(msg->header.frame_id, "cam");
  ASSERT_EQ(msg->data.size(), 24u);
  float first_row[3];
  std::memcpy(first_row, msg->data.data(), sizeof(first_row));
  EXPECT_EQ(first_row[1], 0.5f);
  const cv::Mat back = toDepthMetres(*msg);
  EXPECT_TRUE(std::isnan(back.at<float>(0, 0)));  // 0 m is invalid
  EXPECT_EQ(back.at<float>(1, 2), 2.5f);
  EXPECT_THROW(toFloatImage(cv::Mat(2, 2, CV_8UC1), header), carve::Error);
}

// The same message fields and bytes (header included).
void expectSameImage(const sensor_msgs::Image& a, const sensor_msgs::Image& b) {
  EXPECT_EQ(a.header.seq, b.header.seq);
  EXPECT_EQ(a.header.stamp, b.header.stamp);
  EXPECT_EQ(a.header.frame_id, b.header.frame_id);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.encoding, b.encoding);
  EXPECT_EQ(a.is_bigendian, b.is_bigendian);
  EXPECT_EQ(a.step, b.step);
  EXPECT_TRUE(a.data == b.data);
}

TEST(ConversionsTest, ImagesEqualCvBridgesMessageByteForByte) {
  std_msgs::Header header;
  header.seq = 7;
  header.stamp = ros::Time(12, 345);
  header.frame_id = "cam";
  cv::Mat depth(39, 52, CV_32FC1);
  cv::randu(depth, cv::Scalar(-1.0), cv::Scalar(5.0));
  depth.at<float>(3, 4) = std::numeric_limits<float>::quiet_NaN();
  cv::Mat rgb(39, 52, CV_8UC3);
  cv::randu(rgb, cv::Scalar::all(0), cv::Scalar::all(256));
  // Dense images and views with row padding (copied row by row).
  const cv::Mat depth_view = depth(cv::Rect(3, 2, 31, 17));
  const cv::Mat rgb_view = rgb(cv::Rect(5, 1, 29, 20));
  ASSERT_FALSE(depth_view.isContinuous());
  ASSERT_FALSE(rgb_view.isContinuous());
  for (const cv::Mat& d : {depth, depth_view}) {
    expectSameImage(
        *toFloatImage(d, header),
        *cv_bridge::CvImage(header, sensor_msgs::image_encodings::TYPE_32FC1, d).toImageMsg());
  }
  for (const cv::Mat& c : {rgb, rgb_view}) {
    expectSameImage(
        *toRgbImage(c, header),
        *cv_bridge::CvImage(header, sensor_msgs::image_encodings::RGB8, c).toImageMsg());
  }
  const cv::Mat empty(0, 0, CV_32FC1);
  expectSameImage(
      *toFloatImage(empty, header),
      *cv_bridge::CvImage(header, sensor_msgs::image_encodings::TYPE_32FC1, empty).toImageMsg());
}

TEST(ConversionsTest, RgbImageRoundTripsAndRefusesOtherTypes) {
  cv::Mat rgb(2, 3, CV_8UC3);
  for (int i = 0; i < 6; ++i) rgb.at<cv::Vec3b>(i / 3, i % 3) = cv::Vec3b(i, 10 + i, 20 + i);
  std_msgs::Header header;
  header.frame_id = "cam";
  const auto msg = toRgbImage(rgb, header);
  EXPECT_EQ(msg->encoding, "rgb8");
  EXPECT_EQ(msg->step, 9u);
  EXPECT_EQ(msg->header.frame_id, "cam");
  const cv::Mat back = toRgb(*msg);
  EXPECT_EQ(cv::norm(back, rgb, cv::NORM_INF), 0.0);
  EXPECT_THROW(toRgbImage(cv::Mat(2, 2, CV_8UC1), header), carve::Error);
}

TEST(ConversionsTest, RectifiedCameraInfoGivesP) {
  const carve::geometry::PinholeCamera camera{500.0, 510.0, 320.0, 240.0, 640, 480};
  sensor_msgs::CameraInfo info = *toCameraInfo(camera, std_msgs::Header());
  info.P[0] = 480.0;  // image_proc's rectified camera
  info.P[2] = 315.0;
  info.P[5] = 490.0;
  info.P[6] = 236.0;
  const auto rectified = fromCameraInfo(info, carve::CameraMatrix::kP);
  EXPECT_EQ(rectified.fx, 480.0);
  EXPECT_EQ(rectified.cx, 315.0);
  EXPECT_EQ(rectified.fy, 490.0);
  EXPECT_EQ(rectified.cy, 236.0);
  EXPECT_EQ(fromCameraInfo(info).fx, 500.0);
}

TEST(ConversionsTest, BadCameraInfoIsNamed) {
  const carve::geometry::PinholeCamera camera{500.0, 510.0, 320.0, 240.0, 640, 480};
  sensor_msgs::CameraInfo info = *toCameraInfo(camera, std_msgs::Header());
  EXPECT_EQ(errorOf([&] { fromCameraInfo(info); }), "accepted");
  sensor_msgs::CameraInfo zero_fx = info;
  zero_fx.K[0] = 0.0;
  EXPECT_EQ(errorOf([&] { fromCameraInfo(zero_fx); }),
            "camera_info: K[0] (fx) must be > 0, got 0 (an uncalibrated camera)");
  sensor_msgs::CameraInfo negative_fy = info;
  negative_fy.K[4] = -510.0;
  EXPECT_EQ(errorOf([&] { fromCameraInfo(negative_fy); }),
            "camera_info: K[4] (fy) must be > 0, got -510");
  sensor_msgs::CameraInfo nan_cx = info;
  nan_cx.K[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(errorOf([&] { fromCameraInfo(nan_cx); }), "camera_info: K[2] must be finite, got nan");
  sensor_msgs::CameraInfo no_size = info;
  no_size.width = 0;
  EXPECT_EQ(errorOf([&] { fromCameraInfo(no_size); }),
            "camera_info: width and height must be > 0, got 0x480");
  EXPECT_EQ(errorOf([&] { fromCameraInfo(sensor_msgs::CameraInfo()); }),
            "camera_info: width and height must be > 0, got 0x0");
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

TEST(ConversionsTest, OrganisedCloudIsPackedXyzRgbConfidenceAndUnprojectsDepth) {
  cv::Mat depth(2, 3, CV_32FC1, cv::Scalar(2.0f));
  depth.at<float>(1, 2) = std::numeric_limits<float>::quiet_NaN();
  cv::Mat rgb(2, 3, CV_8UC3, cv::Scalar(10, 20, 30));
  cv::Mat conf(2, 3, CV_32FC1, cv::Scalar(3.5f));
  const carve::geometry::PinholeCamera camera{2.0, 4.0, 1.0, 0.5, 3, 2};
  const auto cloud = toOrganisedCloud(depth, rgb, conf, camera, std_msgs::Header());
  EXPECT_EQ(cloud->height, 2u);
  EXPECT_EQ(cloud->width, 3u);
  EXPECT_EQ(cloud->point_step, 20u);
  EXPECT_FALSE(cloud->is_dense);
  ASSERT_EQ(cloud->fields.size(), 5u);
  EXPECT_EQ(cloud->fields[3].name, "rgb");
  EXPECT_EQ(cloud->fields[3].offset, 12u);
  EXPECT_EQ(cloud->fields[4].name, "confidence");
  EXPECT_EQ(cloud->fields[4].offset, 16u);
  auto point = [&](int v, int u) {
    return reinterpret_cast<const float*>(&cloud->data[v * cloud->row_step + u * 20]);
  };
  // Pixel (u=0, v=0): x = (0-1)/2*2 = -1, y = (0-0.5)/4*2 = -0.25, z = 2.
  EXPECT_FLOAT_EQ(point(0, 0)[0], -1.0f);
  EXPECT_FLOAT_EQ(point(0, 0)[1], -0.25f);
  EXPECT_FLOAT_EQ(point(0, 0)[2], 2.0f);
  EXPECT_FLOAT_EQ(point(0, 0)[4], 3.5f);
  EXPECT_TRUE(std::isnan(point(1, 2)[0]));
  std::uint32_t packed;
  std::memcpy(&packed, &cloud->data[12], 4);
  EXPECT_EQ(packed & 0xffffffu, (10u << 16) | (20u << 8) | 30u);
}

// toOrganisedCloud written the plain way (per pixel at<>, the pinhole maths inline, a zeroed
// buffer; x y z rgb confidence, 20 bytes a point): the reference its message must equal byte
// for byte.
std::vector<std::uint8_t> referenceCloudData(const cv::Mat& depth, const cv::Mat& rgb,
                                             const cv::Mat& confidence,
                                             const carve::geometry::PinholeCamera& camera) {
  std::vector<std::uint8_t> data(static_cast<std::size_t>(depth.rows) * depth.cols * 20, 0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      std::uint8_t* point = &data[(static_cast<std::size_t>(v) * depth.cols + u) * 20];
      const float z = depth.at<float>(v, u);
      float xyz[3] = {nan, nan, nan};
      if (std::isfinite(z) && z > 0.0f) {
        xyz[0] = static_cast<float>((u - camera.cx) / camera.fx * z);
        xyz[1] = static_cast<float>((v - camera.cy) / camera.fy * z);
        xyz[2] = z;
      }
      std::memcpy(point, xyz, sizeof(xyz));
      std::uint32_t packed = 0xffffffffu;
      if (!rgb.empty()) {
        const int row =
            std::min(rgb.rows - 1, static_cast<int>(v * (double(rgb.rows) / depth.rows)));
        const int col =
            std::min(rgb.cols - 1, static_cast<int>(u * (double(rgb.cols) / depth.cols)));
        const cv::Vec3b& c = rgb.at<cv::Vec3b>(row, col);
        packed = 0xff000000u | (std::uint32_t{c[0]} << 16) | (std::uint32_t{c[1]} << 8) | c[2];
      }
      std::memcpy(point + 12, &packed, 4);
      const float conf = confidence.empty() ? 1.0f : confidence.at<float>(v, u);
      std::memcpy(point + 16, &conf, 4);
    }
  }
  return data;
}

TEST(ConversionsTest, OrganisedCloudEqualsAReferenceUnprojectionByteForByte) {
  struct Case {
    int width, height, rgb_width, rgb_height;
    bool confidence;
  };
  for (const Case& c :
       {Case{518, 392, 518, 392, true}, Case{64, 48, 640, 480, true}, Case{53, 31, 17, 40, false},
        Case{40, 30, 0, 0, true}, Case{7, 5, 0, 0, false}}) {
    SCOPED_TRACE(std::to_string(c.width) + "x" + std::to_string(c.height) + " rgb " +
                 std::to_string(c.rgb_width) + "x" + std::to_string(c.rgb_height));
    cv::Mat depth(c.height, c.width, CV_32FC1);
    cv::randu(depth, cv::Scalar(-0.5), cv::Scalar(6.0));  // about 8% invalid (<= 0)
    depth.at<float>(0, 1) = std::numeric_limits<float>::quiet_NaN();
    depth.at<float>(c.height - 1, 0) = std::numeric_limits<float>::infinity();
    cv::Mat rgb;
    if (c.rgb_width > 0) {
      rgb.create(c.rgb_height, c.rgb_width, CV_8UC3);
      cv::randu(rgb, cv::Scalar::all(0), cv::Scalar::all(256));
    }
    cv::Mat confidence;
    if (c.confidence) {
      confidence.create(c.height, c.width, CV_32FC1);
      cv::randu(confidence, cv::Scalar(0.0), cv::Scalar(10.0));
    }
    // Intrinsics of another size than the depth: only fx, fy, cx, cy are used.
    const carve::geometry::PinholeCamera camera{
        0.83 * c.width, 0.91 * c.width, 0.5 * c.width - 0.37, 0.5 * c.height + 1.3, 1, 1};
    std_msgs::Header header;
    header.frame_id = "cam";
    const auto cloud = toOrganisedCloud(depth, rgb, confidence, camera, header);
    EXPECT_EQ(cloud->header.frame_id, "cam");
    EXPECT_EQ(cloud->row_step, 20u * c.width);
    EXPECT_TRUE(cloud->data == referenceCloudData(depth, rgb, confidence, camera));
  }
  // Views with row padding are read through their row pointers.
  cv::Mat depth(30, 40, CV_32FC1);
  cv::randu(depth, cv::Scalar(0.1), cv::Scalar(6.0));
  cv::Mat confidence(30, 40, CV_32FC1);
  cv::randu(confidence, cv::Scalar(0.0), cv::Scalar(10.0));
  cv::Mat rgb(30, 40, CV_8UC3);
  cv::randu(rgb, cv::Scalar::all(0), cv::Scalar::all(256));
  const cv::Rect roi(3, 4, 25, 21);
  const carve::geometry::PinholeCamera camera{30.0, 31.0, 12.5, 10.0, 25, 21};
  const auto cloud =
      toOrganisedCloud(depth(roi), rgb(roi), confidence(roi), camera, std_msgs::Header());
  EXPECT_TRUE(cloud->data == referenceCloudData(depth(roi).clone(), rgb(roi).clone(),
                                                confidence(roi).clone(), camera));
}

TEST(ConversionsTest, PclReadsTheCloudAsPointXyzrgbByFieldName) {
  // What a PCL user does with the topic: pcl::fromROSMsg maps the fields by name, whatever the
  // offsets, so the packed layout reads as PointXYZRGB point for point.
  cv::Mat depth(3, 4, CV_32FC1);
  cv::randu(depth, cv::Scalar(0.5), cv::Scalar(5.0));
  depth.at<float>(2, 1) = 0.0f;  // a hole: NaN in both
  cv::Mat rgb(3, 4, CV_8UC3);
  cv::randu(rgb, cv::Scalar::all(0), cv::Scalar::all(256));
  const carve::geometry::PinholeCamera camera{3.0, 3.5, 1.5, 1.0, 4, 3};
  const auto cloud = toOrganisedCloud(depth, rgb, cv::Mat(), camera, std_msgs::Header());
  pcl::PointCloud<pcl::PointXYZRGB> pcl_cloud;
  pcl::fromROSMsg(*cloud, pcl_cloud);
  ASSERT_EQ(pcl_cloud.width, 4u);
  ASSERT_EQ(pcl_cloud.height, 3u);
  for (int v = 0; v < 3; ++v) {
    for (int u = 0; u < 4; ++u) {
      const pcl::PointXYZRGB& p = pcl_cloud.at(u, v);
      const float* xyz = reinterpret_cast<const float*>(&cloud->data[v * cloud->row_step + u * 20]);
      if (u == 1 && v == 2) {
        EXPECT_TRUE(std::isnan(p.z));
      } else {
        EXPECT_FLOAT_EQ(p.x, xyz[0]);
        EXPECT_FLOAT_EQ(p.y, xyz[1]);
        EXPECT_FLOAT_EQ(p.z, depth.at<float>(v, u));
      }
      const cv::Vec3b c = rgb.at<cv::Vec3b>(v, u);
      EXPECT_EQ(p.r, c[0]);
      EXPECT_EQ(p.g, c[1]);
      EXPECT_EQ(p.b, c[2]);
    }
  }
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
