#pragma once

#include <sensor_msgs/CompressedImage.h>
#include <opencv2/core.hpp>

// sensor_msgs/CompressedImage -> core images, the compressed counterpart of conversions.h's
// toRgb / toDepthMetres (Debian ships no compressed image_transport plugin, so the nodelet decodes
// itself). The payload is validated before decoding (carve::peekCompressedHeader: signature,
// structure, image limits), so truncated, corrupt or oversized data is a carve::Error and never a
// partial image or a huge allocation. Errors name the message's frame and format, e.g.
// "CompressedImage (frame 'camera', format 'rgb8; jpeg compressed bgr8'): JPEG (5120 bytes):
// truncated (no EOI marker after the scan data)".
namespace carve_ros {

// JPEG / PNG colour ("<enc>; jpeg|png compressed <target>", or "jpeg" / "png") -> CV_8UC3 RGB.
// See carve::decodeCompressedColour.
cv::Mat toRgb(const sensor_msgs::CompressedImage& image);

// compressedDepth ("16UC1; compressedDepth png" millimetres, "32FC1; compressedDepth png" inverse
// depth) or a 16-bit PNG ("16UC1; png compressed ") -> CV_32FC1 metres, NaN invalid.
// See carve::decodeCompressedDepth.
cv::Mat toDepthMetres(const sensor_msgs::CompressedImage& image);

}  // namespace carve_ros
