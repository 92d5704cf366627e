#include "carve_ros/core/engine/flop_count.h"

namespace carve::engine {
namespace {

double block(double n, double c, double m) {
  return 2 * n * (4 * c * c + 2 * c * m) + 4 * n * n * c;
}

double conv(double out_px, double cin, double cout, double k) {
  return 2 * out_px * cin * cout * k * k;
}

double ceilHalf(double v) { return static_cast<double>((static_cast<long>(v) + 1) / 2); }

// One frame through a DPT head.
double dptFrame(const DptHeadConfig& d, double dim_in, double gh, double gw, double out_px) {
  const auto& oc = d.out_channels;
  const double f = d.features, p = gh * gw;
  const double px[4] = {16 * p, 4 * p, p, ceilHalf(gh) * ceilHalf(gw)};
  double flops = 0;
  for (int k = 0; k < 4; ++k) flops += conv(p, dim_in, oc[k], 1);  // projects
  flops += conv(p, oc[0], oc[0], 4) + conv(p, oc[1], oc[1], 2) + conv(px[3], oc[3], oc[3], 3);
  for (int k = 0; k < 4; ++k) flops += conv(px[k], oc[k], f, 3);  // layerN_rn
  const double rcu_count[4] = {2, 2, 2, 1};                       // refinenet1..4
  for (int k = 0; k < 4; ++k) flops += rcu_count[k] * 2 * conv(px[k], f, f, 3);
  const double out_conv_px[4] = {64 * p, 16 * p, 4 * p, p};  // after each refinenet's resize
  for (int k = 0; k < 4; ++k) flops += conv(out_conv_px[k], f, f, 1);
  flops += conv(64 * p, f, f / 2, 3);  // output_conv1
  flops += conv(out_px, f / 2, 32, 3) + conv(out_px, 32, d.output_dim, 1);
  return flops;
}

}  // namespace

FlopBreakdown countGflop(const ModelConfig& config, int frames, int height, int width) {
  const double s = frames, p = config.patch_size;
  const double gh = height / config.patch_size, gw = width / config.patch_size, patches = gh * gw;
  const auto& e = config.encoder;
  const auto& a = config.aggregator;
  const double c = a.embed_dim;
  const double me = static_cast<double>(static_cast<long>(e.embed_dim * e.mlp_ratio));
  const double ma = static_cast<double>(static_cast<long>(a.embed_dim * a.mlp_ratio));
  const double special = 1 + e.num_register_tokens;
  auto encoderCost = [&](double num_patches) {
    return s * (2 * num_patches * e.embed_dim * 3 * p * p +
                e.depth * block(special + num_patches, e.embed_dim, me));
  };
  FlopBreakdown out;
  const double scale = config.carve.enabled ? config.carve.highres_scale : 1;
  out.encoder = encoderCost(patches);
  if (config.carve.enabled) {
    const double high = patches * scale * scale;
    out.encoder += encoderCost(high);
    out.fusion =
        config.carve.fusion_blocks * s *
        (2 * patches * c * c + 4 * high * c * c + 4 * patches * high * c + 2 * patches * c * c);
  }
  const double n = special + patches;
  out.aggregator = a.depth * (s * block(n, c, ma) + block(s * n, c, ma));
  const auto& ch = config.camera_head;
  const double d = ch.dim_in;
  const double mc = static_cast<double>(static_cast<long>(d * ch.mlp_ratio));
  out.camera_head =
      ch.iterations * (ch.trunk_depth * block(s, d, mc) + 2 * s * (9 * d + d * 3 * d) +
                       2 * s * (d * (d / 2) + (d / 2) * 9));
  const double out_px = static_cast<double>(height) * width * scale * scale;
  out.depth_head = s * dptFrame(config.depth_head, 2 * c, gh, gw, out_px);
  out.point_head = s * dptFrame(config.point_head, 2 * c, gh, gw, out_px);
  for (double* v : {&out.encoder, &out.fusion, &out.aggregator, &out.camera_head, &out.depth_head,
                    &out.point_head}) {
    *v *= 1e-9;
  }
  return out;
}

}  // namespace carve::engine
