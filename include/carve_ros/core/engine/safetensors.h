#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace carve::engine {

enum class DType { kF32, kF16, kBF16 };

const char* dtypeName(DType dtype);  // "F32", "F16", "BF16"

// One tensor inside a memory-mapped safetensors file (no copy, little-endian, row-major).
struct TensorView {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<std::int64_t> shape;
  const void* data = nullptr;
  std::size_t nbytes = 0;
  std::int64_t numel() const;
};

// A strictly validated, read-only, memory-mapped safetensors file. Torch-free so that tools and
// tests that only inspect files compile fast. Every problem throws carve::Error naming the file
// (and the tensor where there is one) with what was expected and what was found.
class SafetensorsFile {
 public:
  static SafetensorsFile open(const std::string& path);

  SafetensorsFile(SafetensorsFile&&) noexcept;
  SafetensorsFile& operator=(SafetensorsFile&&) noexcept;
  ~SafetensorsFile();

  const std::string& path() const;
  std::vector<std::string> names() const;  // in file order (ascending offset)
  bool contains(const std::string& name) const;
  const TensorView& tensor(const std::string& name) const;  // throws if absent
  const std::map<std::string, std::string>& metadata() const;

 private:
  struct Impl;
  explicit SafetensorsFile(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace carve::engine
