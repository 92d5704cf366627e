#include "carve_ros/core/eval/ply.h"

#include <cstring>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <string>

#include "carve_ros/core/common/error.h"

namespace carve::eval {
namespace {

struct Property {
  std::string name;
  std::string type;
  int size = 0;
  bool is_list = false;
};

int typeSize(const std::string& type) {
  if (type == "char" || type == "uchar" || type == "int8" || type == "uint8") return 1;
  if (type == "short" || type == "ushort" || type == "int16" || type == "uint16") return 2;
  if (type == "int" || type == "uint" || type == "float" || type == "int32" || type == "uint32" ||
      type == "float32") {
    return 4;
  }
  if (type == "double" || type == "float64") return 8;
  return 0;
}

double readBinary(const char* p, const std::string& type) {
  switch (typeSize(type)) {
    case 1:
      return (type == "char" || type == "int8")
                 ? static_cast<double>(*reinterpret_cast<const std::int8_t*>(p))
                 : static_cast<double>(*reinterpret_cast<const std::uint8_t*>(p));
    case 2: {
      std::uint16_t v;
      std::memcpy(&v, p, 2);
      return (type == "short" || type == "int16") ? static_cast<std::int16_t>(v) : v;
    }
    case 4: {
      if (type == "float" || type == "float32") {
        float f;
        std::memcpy(&f, p, 4);
        return f;
      }
      std::uint32_t v;
      std::memcpy(&v, p, 4);
      return (type == "int" || type == "int32") ? static_cast<std::int32_t>(v) : v;
    }
    default: {
      double d;
      std::memcpy(&d, p, 8);
      return d;
    }
  }
}

}  // namespace

PointCloud readPly(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error("cannot open point cloud " + file.string());
  const std::string where = "point cloud " + file.string();
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0) {
    throw Error(where + ": not a PLY file (first line must be 'ply')");
  }
  std::string format;
  std::size_t vertex_count = 0;
  bool vertex_seen = false, in_vertex = false, vertex_first = true;
  std::vector<Property> properties;
  while (true) {
    if (!std::getline(in, line)) throw Error(where + ": header has no end_header");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "format") {
      words >> format;
    } else if (keyword == "element") {
      std::string name;
      std::size_t count = 0;
      words >> name >> count;
      in_vertex = name == "vertex";
      if (in_vertex) {
        vertex_seen = true;
        vertex_count = count;
      } else if (!vertex_seen && count > 0) {
        vertex_first = false;
      }
    } else if (keyword == "property" && in_vertex) {
      Property p;
      words >> p.type;
      if (p.type == "list") {
        p.is_list = true;
      } else {
        words >> p.name;
        p.size = typeSize(p.type);
        if (p.size == 0) throw Error(where + ": unknown property type '" + p.type + "'");
      }
      properties.push_back(p);
    } else if (keyword == "end_header") {
      break;
    }
  }
  if (!vertex_seen) throw Error(where + ": no vertex element");
  if (!vertex_first) throw Error(where + ": elements before 'vertex' are not supported");
  int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1;
  for (int i = 0; i < static_cast<int>(properties.size()); ++i) {
    if (properties[i].is_list) throw Error(where + ": list properties on vertices unsupported");
    const auto& n = properties[i].name;
    if (n == "x") ix = i;
    if (n == "y") iy = i;
    if (n == "z") iz = i;
    if (n == "red" || n == "r") ir = i;
    if (n == "green" || n == "g") ig = i;
    if (n == "blue" || n == "b") ib = i;
  }
  if (ix < 0 || iy < 0 || iz < 0) throw Error(where + ": vertex lacks x, y or z");
  const bool colored = ir >= 0 && ig >= 0 && ib >= 0;
  PointCloud cloud;
  cloud.points.reserve(vertex_count);
  std::vector<double> v(properties.size());
  auto store = [&]() {
    cloud.points.emplace_back(static_cast<float>(v[ix]), static_cast<float>(v[iy]),
                              static_cast<float>(v[iz]));
    if (colored) {
      cloud.colors.push_back({static_cast<std::uint8_t>(v[ir]), static_cast<std::uint8_t>(v[ig]),
                              static_cast<std::uint8_t>(v[ib])});
    }
  };
  if (format == "ascii") {
    for (std::size_t k = 0; k < vertex_count; ++k) {
      for (auto& value : v) {
        if (!(in >> value)) {
          throw Error(where + ": truncated or malformed at vertex " + std::to_string(k) + " of " +
                      std::to_string(vertex_count));
        }
      }
      store();
    }
  } else if (format == "binary_little_endian") {
    std::size_t stride = 0;
    for (const auto& p : properties) stride += p.size;
    std::vector<char> row(stride);
    for (std::size_t k = 0; k < vertex_count; ++k) {
      if (!in.read(row.data(), static_cast<std::streamsize>(stride))) {
        throw Error(where + ": truncated at vertex " + std::to_string(k) + " of " +
                    std::to_string(vertex_count));
      }
      std::size_t offset = 0;
      for (std::size_t i = 0; i < properties.size(); ++i) {
        v[i] = readBinary(row.data() + offset, properties[i].type);
        offset += properties[i].size;
      }
      store();
    }
  } else {
    throw Error(where + ": format '" + format +
                "' unsupported (supported: ascii, binary_little_endian)");
  }
  return cloud;
}

void writePly(const std::filesystem::path& file, const PointCloud& cloud, PlyFormat format) {
  std::ofstream out(file, std::ios::binary);
  if (!out) throw Error("cannot write point cloud " + file.string());
  // Colours only when there is one per point (never reads past `colors`).
  const bool colored = cloud.hasColors() && cloud.colors.size() == cloud.points.size();
  out << "ply\nformat " << (format == PlyFormat::kAscii ? "ascii" : "binary_little_endian")
      << " 1.0\n"
      << "element vertex " << cloud.points.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n";
  if (colored) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out << "end_header\n" << std::setprecision(9);
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    const auto& p = cloud.points[i];
    if (format == PlyFormat::kAscii) {
      out << p.x() << ' ' << p.y() << ' ' << p.z();
      if (colored) {
        out << ' ' << int(cloud.colors[i][0]) << ' ' << int(cloud.colors[i][1]) << ' '
            << int(cloud.colors[i][2]);
      }
      out << '\n';
    } else {
      out.write(reinterpret_cast<const char*>(p.data()), 12);
      if (colored) out.write(reinterpret_cast<const char*>(cloud.colors[i].data()), 3);
    }
  }
  if (!out) throw Error("failed writing point cloud " + file.string());
}

}  // namespace carve::eval
