// One definition per option: a table that binds dotted keys ("section.key" or "key") to the
// fields of a caller's option structs, with their ranges, and uses that one definition for
//   - loading a YAML file (unknown keys rejected, errors name the file and the dotted key),
//   - command-line overrides (`Set("input.camera", "3", "--camera")`, same ranges and messages),
//   - emitting the effective configuration (every field, parseable by Load).
// Sections nest one level. The table holds pointers into the caller's structs, which must
// outlive it; it owns nothing else. Not thread-safe.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "movedepth/core/status.h"

namespace YAML {
class Node;
class Emitter;
}  // namespace YAML

namespace movedepth {

class YamlFields;

class OptionTable {
 public:
  void AddDouble(const std::string& path, double* field, double lo, double hi, std::string help = "");
  void AddInt(const std::string& path, int* field, int lo, int hi, std::string help = "");
  void AddBool(const std::string& path, bool* field, std::string help = "");
  // `allowed` empty: any string.
  void AddString(const std::string& path, std::string* field, std::vector<std::string> allowed = {},
                 std::string help = "");
  // An enum stored by name: `names` lists every value and its YAML spelling.
  template <typename E>
  void AddEnum(const std::string& path, E* field, std::vector<std::pair<std::string, E>> names, std::string help = "");
  // A key that no longer exists: loading it fails with `why` (e.g. where its value comes from now).
  void AddRemoved(const std::string& path, std::string why);

  // Reads every bound key present in `root` (a mapping, or null/empty: nothing to read). `source`
  // names the file in messages.
  Status Load(const YAML::Node& root, const std::string& source);
  // A YAML file; an empty or comment-only file is valid (every key is optional).
  Status LoadFile(const std::string& path);
  // A command-line override: `value` is parsed as a YAML scalar and checked like a file's value;
  // `source` names the flag in messages (e.g. "--camera").
  Status Set(const std::string& path, const std::string& value, const std::string& source);

  // Every bound field (not the removed ones), in the order added, with the help as comments.
  std::string ToYaml() const;
  std::vector<std::string> Paths() const;

 private:
  struct Entry {
    std::string section, key, help;
    std::function<Status(YamlFields&)> read;
    std::function<void(YAML::Emitter&)> emit;
    std::string removed_why;  // non-empty: a removed key
  };
  void Add(const std::string& path, std::string help, std::function<Status(YamlFields&)> read,
           std::function<void(YAML::Emitter&)> emit);
  void AddEnumImpl(const std::string& path, std::vector<std::string> names, std::function<int()> get,
                   std::function<void(int)> set, std::string help);
  const Entry* Find(const std::string& path) const;

  std::vector<Entry> entries_;
};

template <typename E>
void OptionTable::AddEnum(const std::string& path, E* field, std::vector<std::pair<std::string, E>> names,
                          std::string help) {
  std::vector<std::string> spelled;
  for (const auto& n : names) spelled.push_back(n.first);
  AddEnumImpl(
      path, spelled,
      [field, names]() {
        for (size_t i = 0; i < names.size(); ++i) {
          if (names[i].second == *field) return static_cast<int>(i);
        }
        return 0;
      },
      [field, names](int i) { *field = names[static_cast<size_t>(i)].second; }, std::move(help));
}

}  // namespace movedepth
