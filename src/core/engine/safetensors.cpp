#include "carve_ros/core/engine/safetensors.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <unordered_map>

#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::engine {
namespace {

// The reference implementation refuses headers above 100 MB; a real header is a few hundred KB.
constexpr std::uint64_t kMaxHeaderBytes = 100ull << 20;

std::size_t itemSize(DType dtype) { return dtype == DType::kF32 ? 4 : 2; }

bool parseDType(const std::string& name, DType* dtype) {
  if (name == "F32") {
    *dtype = DType::kF32;
  } else if (name == "F16") {
    *dtype = DType::kF16;
  } else if (name == "BF16") {
    *dtype = DType::kBF16;
  } else {
    return false;
  }
  return true;
}

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw Error("safetensors file '" + path + "': " + what);
}

[[noreturn]] void failTensor(const std::string& path, const std::string& tensor,
                             const std::string& what) {
  fail(path, "tensor '" + tensor + "': " + what);
}

// Reads a non-negative integer from a JSON value, or throws naming `field`.
std::uint64_t readIndex(const nlohmann::json& value, const std::string& path,
                        const std::string& tensor, const std::string& field) {
  if (value.is_number_unsigned()) return value.get<std::uint64_t>();
  if (value.is_number_integer() && value.get<std::int64_t>() >= 0) {
    return static_cast<std::uint64_t>(value.get<std::int64_t>());
  }
  failTensor(path, tensor, field + " must hold non-negative integers, found " + value.dump());
}

}  // namespace

const char* dtypeName(DType dtype) {
  switch (dtype) {
    case DType::kF32:
      return "F32";
    case DType::kF16:
      return "F16";
    case DType::kBF16:
      return "BF16";
  }
  return "?";
}

std::int64_t TensorView::numel() const {
  std::int64_t n = 1;
  for (std::int64_t d : shape) n *= d;
  return n;
}

struct SafetensorsFile::Impl {
  std::string path;
  void* map = nullptr;
  std::size_t map_size = 0;
  std::vector<TensorView> tensors;  // ascending offset
  std::unordered_map<std::string, std::size_t> index;
  std::map<std::string, std::string> metadata;

  ~Impl() {
    if (map != nullptr) munmap(map, map_size);
  }
};

SafetensorsFile::SafetensorsFile(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SafetensorsFile::SafetensorsFile(SafetensorsFile&&) noexcept = default;
SafetensorsFile& SafetensorsFile::operator=(SafetensorsFile&&) noexcept = default;
SafetensorsFile::~SafetensorsFile() = default;

SafetensorsFile SafetensorsFile::open(const std::string& path) {
  auto impl = std::make_unique<Impl>();
  impl->path = path;

  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(path, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    fail(path, "not a regular file");
  }
  const auto file_size = static_cast<std::uint64_t>(st.st_size);
  if (file_size < 8) {
    ::close(fd);
    fail(path, "file is " + std::to_string(file_size) +
                   " bytes, expected at least 8 (the header length); truncated?");
  }
  void* map = mmap(nullptr, file_size, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);  // the mapping keeps the file alive
  if (map == MAP_FAILED) fail(path, std::string("mmap failed: ") + std::strerror(errno));
  impl->map = map;
  impl->map_size = file_size;
  const auto* bytes = static_cast<const unsigned char*>(map);

  std::uint64_t header_len = 0;
  for (int i = 7; i >= 0; --i) header_len = (header_len << 8) | bytes[i];  // little-endian
  if (header_len > kMaxHeaderBytes) {
    fail(path, "header length " + std::to_string(header_len) + " bytes is absurd (limit " +
                   std::to_string(kMaxHeaderBytes) + "); not a safetensors file?");
  }
  if (header_len > file_size - 8) {
    fail(path, "header length " + std::to_string(header_len) + " bytes exceeds the " +
                   std::to_string(file_size - 8) + " bytes after the length field; truncated?");
  }
  const char* header_begin = reinterpret_cast<const char*>(bytes + 8);
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(header_begin, header_begin + header_len);
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("header is not valid JSON: ") + e.what());
  }
  if (!header.is_object()) {
    fail(path, std::string("header must be a JSON object, found ") + header.type_name());
  }

  const std::uint64_t data_size = file_size - 8 - header_len;
  const unsigned char* data = bytes + 8 + header_len;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const nlohmann::json& entry = it.value();
    if (name == "__metadata__") {
      if (!entry.is_object()) fail(path, "__metadata__ must be an object of strings");
      for (auto m = entry.begin(); m != entry.end(); ++m) {
        if (!m.value().is_string()) {
          fail(path, "__metadata__ value of '" + m.key() + "' must be a string, found " +
                         m.value().dump());
        }
        impl->metadata[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    if (!entry.is_object())
      failTensor(path, name, "entry must be an object, found " + entry.dump());
    for (const char* field : {"dtype", "shape", "data_offsets"}) {
      if (!entry.contains(field)) failTensor(path, name, std::string("missing '") + field + "'");
    }
    TensorView view;
    view.name = name;
    const auto& dtype = entry["dtype"];
    if (!dtype.is_string()) failTensor(path, name, "dtype must be a string, found " + dtype.dump());
    if (!parseDType(dtype.get<std::string>(), &view.dtype)) {
      failTensor(
          path, name,
          "dtype " + dtype.get<std::string>() + " is not supported (expected F32, F16 or BF16)");
    }
    const auto& shape = entry["shape"];
    if (!shape.is_array()) failTensor(path, name, "shape must be an array, found " + shape.dump());
    std::uint64_t numel = 1;
    bool overflow = false;
    for (const auto& d : shape) {
      const std::uint64_t dim = readIndex(d, path, name, "shape");
      if (dim > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
        overflow = true;
      view.shape.push_back(static_cast<std::int64_t>(dim));
      if (dim != 0 && numel > std::numeric_limits<std::uint64_t>::max() / dim) overflow = true;
      numel *= dim;
    }
    const auto& offsets = entry["data_offsets"];
    if (!offsets.is_array() || offsets.size() != 2) {
      failTensor(path, name, "data_offsets must be [begin, end], found " + offsets.dump());
    }
    const std::uint64_t begin = readIndex(offsets[0], path, name, "data_offsets");
    const std::uint64_t end = readIndex(offsets[1], path, name, "data_offsets");
    if (begin > end) {
      failTensor(path, name,
                 "data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
                     "] has begin after end");
    }
    if (end > data_size) {
      failTensor(path, name,
                 "data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
                     "] extend past the data section of " + std::to_string(data_size) +
                     " bytes; truncated?");
    }
    const std::size_t item = itemSize(view.dtype);
    if (overflow || numel > std::numeric_limits<std::uint64_t>::max() / item ||
        numel * item != end - begin) {
      std::ostringstream what;
      what << "shape " << shape.dump() << " of " << dtypeName(view.dtype) << " needs "
           << (overflow ? std::string("too many") : std::to_string(numel * item))
           << " bytes but data_offsets span " << (end - begin) << " bytes";
      failTensor(path, name, what.str());
    }
    view.data = data + begin;
    view.nbytes = static_cast<std::size_t>(end - begin);
    impl->tensors.push_back(std::move(view));
  }

  std::sort(impl->tensors.begin(), impl->tensors.end(),
            [](const TensorView& a, const TensorView& b) { return a.data < b.data; });
  const TensorView* previous = nullptr;
  for (const TensorView& view : impl->tensors) {
    if (view.nbytes == 0) continue;
    if (previous != nullptr &&
        static_cast<const unsigned char*>(view.data) <
            static_cast<const unsigned char*>(previous->data) + previous->nbytes) {
      const auto offset = [&](const TensorView& v) {
        return std::to_string(static_cast<const unsigned char*>(v.data) - data);
      };
      failTensor(path, view.name,
                 "data at offset " + offset(view) + " overlaps tensor '" + previous->name +
                     "' (offsets " + offset(*previous) + " + " + std::to_string(previous->nbytes) +
                     " bytes)");
    }
    previous = &view;
  }
  for (std::size_t i = 0; i < impl->tensors.size(); ++i) impl->index[impl->tensors[i].name] = i;
  return SafetensorsFile(std::move(impl));
}

const std::string& SafetensorsFile::path() const { return impl_->path; }

std::vector<std::string> SafetensorsFile::names() const {
  std::vector<std::string> names;
  names.reserve(impl_->tensors.size());
  for (const TensorView& view : impl_->tensors) names.push_back(view.name);
  return names;
}

bool SafetensorsFile::contains(const std::string& name) const {
  return impl_->index.count(name) != 0;
}

const TensorView& SafetensorsFile::tensor(const std::string& name) const {
  const auto it = impl_->index.find(name);
  if (it == impl_->index.end()) {
    fail(impl_->path, "no tensor named '" + name + "' (the file holds " +
                          std::to_string(impl_->tensors.size()) + " tensors)");
  }
  return impl_->tensors[it->second];
}

const std::map<std::string, std::string>& SafetensorsFile::metadata() const {
  return impl_->metadata;
}

void SafetensorsFile::release(const TensorView& view) const {
  const auto map_begin = reinterpret_cast<std::uintptr_t>(impl_->map);
  const auto map_end = map_begin + impl_->map_size;
  const auto begin = reinterpret_cast<std::uintptr_t>(view.data);
  if (view.data == nullptr || begin < map_begin || begin > map_end ||
      view.nbytes > map_end - begin) {
    fail(impl_->path, "release of tensor '" + view.name +
                          "': its data does not lie in this file's mapping (a view of another "
                          "file?)");
  }
  if (view.nbytes == 0) return;
  // The mapping is PROT_READ and MAP_PRIVATE, so its pages are never copied on write: dropping
  // them loses nothing, the next access maps the file's page again.
  const auto page = static_cast<std::uintptr_t>(sysconf(_SC_PAGESIZE));
  const std::uintptr_t first = begin / page * page;
  const std::uintptr_t last = std::min(map_end, (begin + view.nbytes + page - 1) / page * page);
  // Advisory: on failure the pages merely stay resident.
  madvise(reinterpret_cast<void*>(first), last - first, MADV_DONTNEED);
}

std::size_t SafetensorsFile::residentBytes() const {
  const auto map_begin = reinterpret_cast<std::uintptr_t>(impl_->map);
  const auto map_end = map_begin + impl_->map_size;
  std::ifstream smaps("/proc/self/smaps");
  std::size_t resident_kb = 0;
  bool inside = false;  // the current smaps entry overlaps the mapping
  std::string line;
  while (std::getline(smaps, line)) {
    std::uintptr_t start = 0, end = 0;
    char dash = 0;
    std::istringstream fields(line);
    if (fields >> std::hex >> start >> dash >> end && dash == '-' &&
        line.find(':') > line.find(' ')) {  // an entry's address line, not a "Key: value" line
      inside = start < map_end && end > map_begin;
      continue;
    }
    if (inside && line.compare(0, 4, "Rss:") == 0) {
      std::istringstream value(line.substr(4));
      std::size_t kb = 0;
      value >> kb;
      resident_kb += kb;
    }
  }
  return resident_kb * 1024;
}

}  // namespace carve::engine
