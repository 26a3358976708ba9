// Typed, range-checked access to one YAML mapping that remembers which keys were read,
// so that unknown keys (usually typos) are reported. Errors name the file and the dotted key path.
#pragma once

#include <yaml-cpp/yaml.h>

#include <set>
#include <string>
#include <vector>

#include "movedepth/core/status.h"

namespace movedepth {

class YamlFields {
 public:
  YamlFields(YAML::Node node, std::string file, std::string prefix = "");

  // Each reads an optional key into *out (left unchanged when absent). `required` makes absence an
  // error.
  Status Double(const std::string& key, double* out, double lo, double hi, bool required = false);
  Status Int(const std::string& key, int* out, int lo, int hi, bool required = false);
  Status Bool(const std::string& key, bool* out);
  Status String(const std::string& key, std::string* out, const std::vector<std::string>& allowed,
                bool required = false);
  // A nested mapping; absent gives an empty mapping.
  Result<YamlFields> Child(const std::string& key);

  // A sequence of mappings (e.g. a list of phases); absent gives an empty list. Elements are
  // named "key[i]" in errors.
  Result<std::vector<YamlFields>> List(const std::string& key);

  // Declares a key read by other means (so it is not reported as unknown).
  void MarkKnown(const std::string& key) { known_.insert(key); }

  // Fails on the first key of this mapping that no accessor asked for, or that is given twice
  // (the message names the file, the key and both lines).
  Status CheckNoUnknownKeys() const;

  std::string Path(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }

 private:
  Result<YAML::Node> Lookup(const std::string& key, bool required);

  YAML::Node node_;
  std::string file_;
  std::string prefix_;
  std::set<std::string> known_;
};

// Loads a YAML file whose top level must be a mapping.
Result<YAML::Node> LoadYamlFile(const std::string& path);

}  // namespace movedepth
