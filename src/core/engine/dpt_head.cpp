#include "carve_ros/core/engine/dpt_head.h"

#include <algorithm>
#include <cmath>

#include <ATen/ATen.h>
#include <torch/nn/modules/activation.h>

#include "carve_ros/core/common/error.h"

namespace carve::engine {
namespace {

torch::nn::Conv2d conv(int64_t in, int64_t out, int64_t kernel, int64_t stride, int64_t padding,
                       bool bias = true) {
  return torch::nn::Conv2d(
      torch::nn::Conv2dOptions(in, out, kernel).stride(stride).padding(padding).bias(bias));
}

torch::Tensor resizeBilinear(const torch::Tensor& x, int64_t h, int64_t w) {
  return at::upsample_bilinear2d(x, {h, w}, /*align_corners=*/true, c10::nullopt, c10::nullopt);
}

// [D] sin/cos embedding of positions `pos` [M] (float64): [sin(pos w_i), cos(pos w_i)] with
// w_i = 100^(-i/(D/2)).
torch::Tensor sinCos(const torch::Tensor& pos, int64_t dim) {
  const auto f64 = pos.options().dtype(torch::kDouble);
  torch::Tensor omega = at::arange(dim / 2, f64).div_(static_cast<double>(dim) / 2.0);
  omega = at::pow(100.0, omega).reciprocal_();
  torch::Tensor angles = at::outer(pos, omega);
  return at::cat({angles.sin(), angles.cos()}, 1).to(torch::kFloat);  // [M, D]
}

}  // namespace

void addDptPositionEmbedding(torch::Tensor& x, int64_t image_w, int64_t image_h) {
  const int64_t channels = x.size(1), h = x.size(2), w = x.size(3);
  const double aspect = static_cast<double>(image_w) / static_cast<double>(image_h);
  const double diag = std::sqrt(aspect * aspect + 1.0);
  const double span_x = aspect / diag * static_cast<double>(w - 1) / static_cast<double>(w);
  const double span_y = 1.0 / diag * static_cast<double>(h - 1) / static_cast<double>(h);
  const auto f64 = at::TensorOptions().dtype(torch::kDouble).device(x.device());
  const torch::Tensor xs = at::linspace(-span_x, span_x, w, f64);
  const torch::Tensor ys = at::linspace(-span_y, span_y, h, f64);
  // The first half of the channels depends on the column only, the second on the row only.
  const int64_t half = channels / 2;
  const torch::Tensor emb_x =
      sinCos(xs, half).mul_(0.1).t().view({1, half, 1, w}).to(x.scalar_type());
  const torch::Tensor emb_y =
      sinCos(ys, half).mul_(0.1).t().view({1, half, h, 1}).to(x.scalar_type());
  x.narrow(1, 0, half).add_(emb_x);
  x.narrow(1, half, half).add_(emb_y);
}

ResidualConvUnitImpl::ResidualConvUnitImpl(int64_t features) {
  conv1 = register_module("conv1", conv(features, features, 3, 1, 1));
  conv2 = register_module("conv2", conv(features, features, 3, 1, 1));
}

torch::Tensor ResidualConvUnitImpl::forward(const torch::Tensor& x) {
  const torch::Tensor activated = torch::relu(x);
  torch::Tensor out = conv2->forward(torch::relu(conv1->forward(activated)));
  return out.add_(activated);
}

FeatureFusionBlockImpl::FeatureFusionBlockImpl(int64_t features, bool has_residual) {
  out_conv = register_module("out_conv", conv(features, features, 1, 1, 0));
  if (has_residual) resConfUnit1 = register_module("resConfUnit1", ResidualConvUnit(features));
  resConfUnit2 = register_module("resConfUnit2", ResidualConvUnit(features));
}

torch::Tensor FeatureFusionBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& skip,
                                              std::vector<int64_t> size) {
  torch::Tensor out = x;
  if (!resConfUnit1.is_empty()) out = out + resConfUnit1->forward(skip);
  checkCancel(cancel_, "DPT fusion residual unit");
  out = resConfUnit2->forward(out);
  if (size.empty()) size = {out.size(2) * 2, out.size(3) * 2};
  checkCancel(cancel_, "DPT fusion output convolution");
  return out_conv->forward(resizeBilinear(out, size[0], size[1]));
}

DptHeadImpl::DptHeadImpl(const DptHeadConfig& config, int64_t dim_in, int64_t patch_size)
    : config_(config), patch_size_(patch_size) {
  const auto& oc = config.out_channels;
  const int64_t features = config.features;
  norm = register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim_in})));
  projects = register_module("projects", torch::nn::ModuleList());
  for (int64_t c : oc) projects->push_back(conv(dim_in, c, 1, 1, 0));
  resize_layers = register_module("resize_layers", torch::nn::ModuleList());
  resize_layers->push_back(
      torch::nn::ConvTranspose2d(torch::nn::ConvTranspose2dOptions(oc[0], oc[0], 4).stride(4)));
  resize_layers->push_back(
      torch::nn::ConvTranspose2d(torch::nn::ConvTranspose2dOptions(oc[1], oc[1], 2).stride(2)));
  resize_layers->push_back(torch::nn::Identity());
  resize_layers->push_back(conv(oc[3], oc[3], 3, 2, 1));
  scratch = register_module("scratch", std::make_shared<torch::nn::Module>());
  for (int i = 0; i < 4; ++i) {
    layer_rn.push_back(scratch->register_module("layer" + std::to_string(i + 1) + "_rn",
                                                conv(oc[i], features, 3, 1, 1, /*bias=*/false)));
  }
  for (int i = 0; i < 4; ++i) {
    refinenet.push_back(
        scratch->register_module("refinenet" + std::to_string(i + 1),
                                 FeatureFusionBlock(features, /*has_residual=*/i != 3)));
  }
  output_conv1 = scratch->register_module("output_conv1", conv(features, features / 2, 3, 1, 1));
  output_conv2 = scratch->register_module(
      "output_conv2", torch::nn::Sequential(conv(features / 2, 32, 3, 1, 1), torch::nn::ReLU(),
                                            conv(32, config.output_dim, 1, 1, 0)));
}

void DptHeadImpl::setCancelToken(const CancelToken* token) {
  cancel_ = token;
  for (auto& block : refinenet) block->setCancelToken(token);
}

std::pair<torch::Tensor, torch::Tensor> DptHeadImpl::forward(const AggregatorOutput& tokens,
                                                             int64_t image_h, int64_t image_w,
                                                             int64_t out_h, int64_t out_w) {
  const int64_t frames = tokens.layers.front().size(0);
  std::vector<torch::Tensor> values, confs;
  for (int64_t begin = 0; begin < frames; begin += kFramesPerChunk) {
    const int64_t count = std::min(kFramesPerChunk, frames - begin);
    checkCancel(cancel_, "DPT chunk at frame", static_cast<int>(begin));
    auto [v, c] = forwardChunk(tokens, begin, count, image_h, image_w, out_h, out_w);
    values.push_back(v);
    confs.push_back(c);
  }
  if (values.size() == 1) return {values[0], confs[0]};
  return {torch::cat(values, 0), torch::cat(confs, 0)};
}

std::pair<torch::Tensor, torch::Tensor> DptHeadImpl::forwardChunk(const AggregatorOutput& tokens,
                                                                  int64_t begin, int64_t count,
                                                                  int64_t image_h, int64_t image_w,
                                                                  int64_t out_h, int64_t out_w) {
  const int64_t grid_h = image_h / patch_size_, grid_w = image_w / patch_size_;
  std::vector<torch::Tensor> maps;
  for (int k = 0; k < 4; ++k) {
    const torch::Tensor& layer = tokens.layer(config_.intermediate_layer_idx[k]);
    torch::Tensor x = layer.narrow(0, begin, count)
                          .narrow(1, tokens.patch_start_idx, layer.size(1) - tokens.patch_start_idx)
                          .to(torch::kFloat);
    x = norm->forward(x);  // [B,P,C]
    x = x.permute({0, 2, 1}).reshape({count, x.size(2), grid_h, grid_w});
    x = projects[k]->as<torch::nn::Conv2dImpl>()->forward(x);
    addDptPositionEmbedding(x, image_w, image_h);
    if (k == 0 || k == 1) {
      x = resize_layers[k]->as<torch::nn::ConvTranspose2dImpl>()->forward(x);
    } else if (k == 3) {
      x = resize_layers[k]->as<torch::nn::Conv2dImpl>()->forward(x);
    }
    maps.push_back(x);
  }
  std::vector<torch::Tensor> rn;
  for (int k = 0; k < 4; ++k) rn.push_back(layer_rn[k]->forward(maps[k]));
  maps.clear();
  auto sizeOf = [](const torch::Tensor& t) { return std::vector<int64_t>{t.size(2), t.size(3)}; };
  checkCancel(cancel_, "DPT refinenet", 4);
  torch::Tensor out = refinenet[3]->forward(rn[3], {}, sizeOf(rn[2]));
  checkCancel(cancel_, "DPT refinenet", 3);
  out = refinenet[2]->forward(out, rn[2], sizeOf(rn[1]));
  checkCancel(cancel_, "DPT refinenet", 2);
  out = refinenet[1]->forward(out, rn[1], sizeOf(rn[0]));
  checkCancel(cancel_, "DPT refinenet", 1);
  out = refinenet[0]->forward(out, rn[0], {});
  rn.clear();
  checkCancel(cancel_, "DPT output convolution", 1);
  out = output_conv1->forward(out);
  out = resizeBilinear(out, out_h, out_w);
  addDptPositionEmbedding(out, image_w, image_h);
  checkCancel(cancel_, "DPT output convolution", 2);
  out = output_conv2->forward(out);  // [B,output_dim,oh,ow]

  const torch::Tensor fmap = out.permute({0, 2, 3, 1});
  const torch::Tensor raw = fmap.narrow(-1, 0, config_.output_dim - 1);
  const torch::Tensor raw_conf = fmap.select(-1, config_.output_dim - 1);
  torch::Tensor values;
  const std::string& act = config_.activation;
  if (act == "exp") {
    values = raw.exp();
  } else if (act == "inv_log") {
    values = raw.sign() * raw.abs().expm1();
  } else if (act == "linear") {
    values = raw.clone();
  } else if (act == "relu") {
    values = torch::relu(raw);
  } else if (act == "sigmoid") {
    values = raw.sigmoid();
  } else if (act == "norm_exp") {
    const torch::Tensor d = raw.norm(2, -1, true).clamp_min(1e-8);
    values = raw / d * d.expm1();
  } else if (act == "norm") {
    values = raw / raw.norm(2, -1, true);
  } else if (act == "xy_inv_log") {
    const torch::Tensor z = raw.narrow(-1, 2, 1);
    const torch::Tensor zz = z.sign() * z.abs().expm1();
    values = torch::cat({raw.narrow(-1, 0, 2) * zz, zz}, -1);
  } else {
    throw Error("DPT head: unknown activation '" + act + "'");
  }
  torch::Tensor conf;
  const std::string& cact = config_.conf_activation;
  if (cact == "expp1") {
    conf = raw_conf.exp().add_(1.0);
  } else if (cact == "expp0") {
    conf = raw_conf.exp();
  } else if (cact == "sigmoid") {
    conf = raw_conf.sigmoid();
  } else {
    throw Error("DPT head: unknown conf_activation '" + cact + "'");
  }
  return {values.contiguous(), conf.contiguous()};
}

}  // namespace carve::engine
