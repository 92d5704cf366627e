#pragma once

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace carve::dataset::test {

// A fresh empty folder under the system temp dir, removed on destruction.
class TempDir {
 public:
  explicit TempDir(const std::string& name) {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() / ("carve_" + name + "_" + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline void writeText(const std::filesystem::path& file, const std::string& text) {
  std::ofstream(file) << text;
}

// A BGR image whose pixel (0,0) encodes `value` in the red channel (RGB index 0).
inline void writeColour(const std::filesystem::path& file, int value, int width = 8,
                        int height = 6) {
  cv::Mat bgr(height, width, CV_8UC3, cv::Scalar(10, 20, value));
  cv::imwrite(file.string(), bgr);
}

}  // namespace carve::dataset::test
