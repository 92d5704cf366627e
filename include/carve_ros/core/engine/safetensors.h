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

  // Drops the pages under `view` (a tensor of this file) from this process's resident memory
  // (madvise MADV_DONTNEED on the read-only mapping: the bytes stay valid and are read from the
  // page cache or the disk again on the next access). A loader calls it once it has copied a
  // tensor, so that a checkpoint is never held twice. Pages shared with a neighbouring tensor are
  // dropped too (they fault back in when that one is read). Throws carve::Error naming the
  // tensor when `view` does not point into this file.
  void release(const TensorView& view) const;
  // Bytes of this file's mapping resident in this process (from /proc/self/smaps; 0 where that
  // cannot be read). For tests and memory diagnostics.
  std::size_t residentBytes() const;

 private:
  struct Impl;
  explicit SafetensorsFile(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace carve::engine
