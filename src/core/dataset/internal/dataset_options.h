#pragma once

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace carve::dataset::internal {

// A parsed "kind:path,key=value,..." spec. Readers take the options they know with take*();
// whatever is left afterwards is reported by name (no silent ignoring of a typo).
class DatasetOptions {
 public:
  static DatasetOptions parse(const std::string& spec);

  const std::string& kind() const { return kind_; }
  const std::string& path() const { return path_; }
  const std::string& spec() const { return spec_; }

  bool has(const std::string& key) const { return values_.count(key) > 0; }
  std::optional<std::string> take(const std::string& key);
  std::optional<double> takeDouble(const std::string& key);
  std::optional<long> takeInt(const std::string& key);

  // The options not taken yet, in their spec order, as "key=value" strings.
  std::vector<std::string> remaining() const;
  // Throws carve::Error naming the first unknown option and listing `valid`.
  void requireAllTaken(const std::vector<std::string>& valid) const;

 private:
  std::string spec_;
  std::string kind_;
  std::string path_;
  std::vector<std::string> order_;
  std::map<std::string, std::string> values_;
};

}  // namespace carve::dataset::internal
