// carve_latency_probe: measures CarveNodelet's latency as a subscriber sees it. For every
// window: wall time from the arrival of the image that completed it (the window's last frame) to
// the arrival of that frame's depth, cloud and the window message, and the same without the
// engine's own inference time. Run by scripts/carve bench nodelet (launch/bench_latency.launch).
// Prints a table and, as its last line, one JSON object; exits after ~idle_s without a window.

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <ros/ros.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>

#include "carve_ros/Window.h"
#include "carve_ros/core/geometry/weighted_median.h"

namespace {

using Arrivals = std::map<std::uint64_t, ros::WallTime>;  // stamp (ns) -> wall arrival

struct Sample {
  std::uint64_t stamp = 0;  // the window's last frame
  ros::WallTime image_in;   // arrival of that frame's image
  double window_ms = 0;     // image in -> window message in
  double depth_ms = -1;     // ... -> that frame's depth image (-1: not seen); filled at the end,
  double points_ms = -1;    // since topics need not arrive in the order they were published
  double outputs_ms = 0;    // the latest of the three: every output of the window is out
  double inference_ms = 0, alignment_ms = 0, output_ms = 0;
};

class LatencyProbe {
 public:
  explicit LatencyProbe(ros::NodeHandle& nh, ros::NodeHandle& pnh) {
    pnh.param("idle_s", idle_s_, 8.0);
    pnh.param("flush_s", flush_s_, 2.5);
    pnh.param<std::string>("out", out_path_, "");
    bool clouds = true;  // false: measure without a cloud subscriber (the nodelet skips clouds)
    pnh.param("clouds", clouds, true);
    image_sub_ = nh.subscribe("image", 50, &LatencyProbe::onImage, this);
    depth_sub_ = nh.subscribe("depth", 50, &LatencyProbe::onDepth, this);
    if (clouds) points_sub_ = nh.subscribe("points", 50, &LatencyProbe::onPoints, this);
    window_sub_ = nh.subscribe("window", 50, &LatencyProbe::onWindow, this);
    timer_ = nh.createWallTimer(ros::WallDuration(0.5), &LatencyProbe::onTimer, this);
  }

 private:
  // Callbacks run on several spinner threads, so a large cloud being deserialised does not delay
  // the timestamp of an image arriving meanwhile; the mutex guards the bookkeeping only.
  void remember(Arrivals& arrivals, const ros::Time& stamp) {
    const ros::WallTime now = ros::WallTime::now();
    std::lock_guard<std::mutex> lock(mutex_);
    arrivals[stamp.toNSec()] = now;
    while (arrivals.size() > 4000) arrivals.erase(arrivals.begin());
  }

  void onImage(const sensor_msgs::ImageConstPtr& image) {
    remember(images_, image->header.stamp);
    std::lock_guard<std::mutex> lock(mutex_);
    image_walls_.push_back(ros::WallTime::now().toSec());
    last_activity_ = ros::WallTime::now();
  }
  void onDepth(const sensor_msgs::ImageConstPtr& depth) { remember(depths_, depth->header.stamp); }
  void onPoints(const sensor_msgs::PointCloud2ConstPtr& points) {
    remember(clouds_, points->header.stamp);
  }

  static double since(const Arrivals& arrivals, std::uint64_t stamp, const ros::WallTime& from) {
    const auto it = arrivals.find(stamp);
    return it == arrivals.end() ? -1.0 : (it->second - from).toSec() * 1e3;
  }

  void onWindow(const carve_ros::WindowConstPtr& window) {
    const ros::WallTime now = ros::WallTime::now();
    std::lock_guard<std::mutex> lock(mutex_);
    last_activity_ = now;
    if (window->rejected || window->frame_stamps.empty()) {
      ++rejected_;
      return;
    }
    const std::uint64_t stamp = window->frame_stamps.back().toNSec();
    const auto image = images_.find(stamp);
    if (image == images_.end()) {
      ++unmatched_;
      return;
    }
    Sample s;
    s.stamp = stamp;
    s.image_in = image->second;
    s.window_ms = (now - image->second).toSec() * 1e3;
    s.inference_ms = window->inference_ms;
    s.alignment_ms = window->alignment_ms;
    s.output_ms = window->output_ms;
    // The tail window is finished when the stream goes quiet, not by an image: not a latency.
    if (s.window_ms > flush_s_ * 1e3) {
      ++flushed_;
      return;
    }
    samples_.push_back(s);
    window_walls_.push_back(now.toSec());
    frames_ += window->frame_stamps.size();
  }

  void onTimer(const ros::WallTimerEvent&) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (image_walls_.empty() || (ros::WallTime::now() - last_activity_).toSec() < idle_s_) return;
    for (auto& s : samples_) {
      s.depth_ms = since(depths_, s.stamp, s.image_in);
      s.points_ms = since(clouds_, s.stamp, s.image_in);
      s.outputs_ms = std::max({s.window_ms, s.depth_ms, s.points_ms});
    }
    report();
    ros::shutdown();
  }

  static double medianPeriodMs(const std::vector<double>& walls) {
    std::vector<double> periods;
    for (std::size_t i = 1; i < walls.size(); ++i) periods.push_back(walls[i] - walls[i - 1]);
    return periods.empty() ? 0.0 : carve::geometry::percentile(periods, 50.0) * 1e3;
  }

  template <typename Field>
  std::vector<double> column(Field field) const {
    std::vector<double> values;
    for (const auto& s : samples_) {
      const double v = field(s);
      if (v >= 0) values.push_back(v);
    }
    return values;
  }

  void report() const {
    const auto window = column([](const Sample& s) { return s.window_ms; });
    const auto outputs = column([](const Sample& s) { return s.outputs_ms; });
    const auto depth = column([](const Sample& s) { return s.depth_ms; });
    const auto points = column([](const Sample& s) { return s.points_ms; });
    const auto inference = column([](const Sample& s) { return s.inference_ms; });
    const auto alignment = column([](const Sample& s) { return s.alignment_ms; });
    const auto output = column([](const Sample& s) { return s.output_ms; });
    const auto non_network = column([](const Sample& s) { return s.outputs_ms - s.inference_ms; });
    const double frame_period = medianPeriodMs(image_walls_);
    const double window_period = medianPeriodMs(window_walls_);
    auto pct = [](const std::vector<double>& v, double p) {
      return v.empty() ? 0.0 : carve::geometry::percentile(v, p);
    };

    std::printf(
        "carve nodelet latency: %zu windows (%zu frames), %d rejected, %d tail (flush), "
        "%zu images, frame period %.1f ms, window period %.1f ms\n",
        samples_.size(), frames_, rejected_, flushed_, image_walls_.size(), frame_period,
        window_period);
    std::printf("  %-34s %9s %9s %9s\n", "image in -> (ms)", "p50", "p95", "max");
    auto row = [&](const char* name, const std::vector<double>& v) {
      if (v.empty()) {
        std::printf("  %-34s %9s %9s %9s\n", name, "-", "-", "-");
        return;
      }
      std::printf("  %-34s %9.2f %9.2f %9.2f\n", name, pct(v, 50), pct(v, 95),
                  *std::max_element(v.begin(), v.end()));
    };
    row("depth of the last frame", depth);
    row("points of the last frame", points);
    row("window message", window);
    row("all outputs of the window", outputs);
    row("  of which engine inference", inference);
    row("  of which alignment", alignment);
    row("  of which output building", output);
    row("all outputs minus inference", non_network);

    std::ostringstream json;
    json << "{\"windows\": " << samples_.size() << ", \"frames\": " << frames_
         << ", \"rejected\": " << rejected_ << ", \"flushed\": " << flushed_
         << ", \"unmatched\": " << unmatched_ << ", \"frame_period_ms\": " << frame_period
         << ", \"window_period_ms\": " << window_period
         << ", \"latency_ms_p50\": " << pct(outputs, 50)
         << ", \"latency_ms_p95\": " << pct(outputs, 95)
         << ", \"window_latency_ms_p50\": " << pct(window, 50)
         << ", \"depth_latency_ms_p50\": " << pct(depth, 50)
         << ", \"points_latency_ms_p50\": " << pct(points, 50)
         << ", \"inference_ms_p50\": " << pct(inference, 50)
         << ", \"alignment_ms_p50\": " << pct(alignment, 50)
         << ", \"output_ms_p50\": " << pct(output, 50)
         << ", \"non_network_ms_p50\": " << pct(non_network, 50)
         << ", \"non_network_ms_p95\": " << pct(non_network, 95)
         << ", \"latency_over_window_period\": "
         << (window_period > 0 ? pct(outputs, 50) / window_period : 0.0) << "}";
    std::printf("%s\n", json.str().c_str());
    std::fflush(stdout);
    if (!out_path_.empty()) std::ofstream(out_path_) << json.str() << "\n";
  }

  std::mutex mutex_;
  double idle_s_ = 8.0, flush_s_ = 2.5;
  std::string out_path_;
  ros::Subscriber image_sub_, depth_sub_, points_sub_, window_sub_;
  ros::WallTimer timer_;
  Arrivals images_, depths_, clouds_;
  std::vector<double> image_walls_, window_walls_;
  std::vector<Sample> samples_;
  std::size_t frames_ = 0;
  int rejected_ = 0, flushed_ = 0, unmatched_ = 0;
  ros::WallTime last_activity_;
};

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "carve_latency_probe");
  ros::NodeHandle nh, pnh("~");
  LatencyProbe probe(nh, pnh);
  ros::AsyncSpinner spinner(3);
  spinner.start();
  ros::waitForShutdown();
  return 0;
}
