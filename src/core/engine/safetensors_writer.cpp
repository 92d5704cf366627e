#include "carve_ros/core/engine/safetensors_writer.h"

#include <cstdint>
#include <fstream>
#include <set>

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::engine {

void writeSafetensors(const std::string& path, const std::vector<NamedTensor>& tensors,
                      at::ScalarType dtype, const std::map<std::string, std::string>& metadata) {
  const char* dtype_name = dtype == at::kFloat      ? "F32"
                           : dtype == at::kHalf     ? "F16"
                           : dtype == at::kBFloat16 ? "BF16"
                                                    : nullptr;
  if (dtype_name == nullptr) {
    throw Error("safetensors file '" + path + "': cannot write dtype " +
                std::string(c10::toString(dtype)) + " (expected Float, Half or BFloat16)");
  }
  std::vector<at::Tensor> blobs;
  nlohmann::ordered_json header;
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::set<std::string> names;
  std::uint64_t offset = 0;
  for (const NamedTensor& item : tensors) {
    if (item.name.empty() || item.name == "__metadata__" || !names.insert(item.name).second) {
      throw Error("safetensors file '" + path + "': tensor name '" + item.name +
                  "' is empty, reserved or repeated");
    }
    at::Tensor blob = item.tensor.detach().to(at::kCPU, dtype).contiguous();
    const std::uint64_t nbytes = blob.numel() * blob.element_size();
    header[item.name] = {{"dtype", dtype_name},
                         {"shape", blob.sizes().vec()},
                         {"data_offsets", {offset, offset + nbytes}}};
    offset += nbytes;
    blobs.push_back(std::move(blob));
  }
  std::string text = header.empty() ? "{}" : header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');  // keep the data 8-byte aligned, as the format does
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error("safetensors file '" + path + "': cannot open for writing");
  const std::uint64_t length = text.size();
  for (int i = 0; i < 8; ++i) out.put(static_cast<char>((length >> (8 * i)) & 0xff));
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  for (const at::Tensor& blob : blobs) {
    out.write(static_cast<const char*>(blob.data_ptr()),
              static_cast<std::streamsize>(blob.numel() * blob.element_size()));
  }
  out.close();
  if (!out) throw Error("safetensors file '" + path + "': write failed (disk full?)");
}

}  // namespace carve::engine
