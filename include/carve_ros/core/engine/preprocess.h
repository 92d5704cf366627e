#pragma once

// PreprocessMode and PreprocessConfig, Torch- and OpenCV-free.
#include "carve_ros/core/engine/preprocess_config.h"

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "carve_ros/core/engine/window_prediction.h"

namespace carve::engine {

// One frame as the network sees it: 8-bit RGB at network resolution. Torch-free so that the
// streaming and ROS layers can colour points with exactly the pixels the network saw; the
// reference's float input is `rgb / 255` (see image_tensor.h).
struct PreprocessedImage {
  cv::Mat rgb;  // CV_8UC3, RGB order
  PreprocessInfo info;
};

// Any supported image as 8-bit RGB, as PIL's convert("RGB") would give it: CV_8UC3 is taken as
// RGB, CV_8UC4 as RGBA composited on white (PIL's integer alpha_composite), CV_8UC1 as grey,
// CV_16UC1 as grey saturated at 255 (PIL's I;16 -> RGB), CV_16UC3/4 by their high byte (PIL's
// 16-bit PNG decoding). Anything else throws carve::Error naming the type.
cv::Mat toRgb8(const cv::Mat& image);

// PIL's Image.resize(..., BICUBIC) on 8-bit data (CV_8UC1 or CV_8UC3), bit-exact: separable
// two-pass convolution (horizontal first), support widened by the downscale factor (antialias),
// Keys cubic a = -0.5, 22-bit fixed-point coefficients and rounding to 8 bits after each pass.
cv::Mat resizeBicubicPil(const cv::Mat& image, int width, int height);

// Python's round(): halves go to the even neighbour.
int roundHalfEven(double value);

// One image through the reference preprocessing (before any batch padding).
PreprocessedImage preprocessImage(const cv::Mat& image, const PreprocessConfig& config = {});

// A window: every image preprocessed, then, when their sizes differ, padded with white (centred)
// to the largest height and width, as the reference does. Throws on an empty list.
std::vector<PreprocessedImage> preprocessImages(const std::vector<cv::Mat>& images,
                                                const PreprocessConfig& config = {});

// Reads a PNG/JPEG/... keeping its alpha channel and bit depth, in RGB(A) channel order
// (OpenCV's BGR(A) swapped). Throws carve::Error naming the file when it cannot be decoded.
cv::Mat loadImageRgb(const std::string& path);

}  // namespace carve::engine
