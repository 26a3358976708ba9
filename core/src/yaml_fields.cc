#include "movedepth/core/yaml_fields.h"

#include <cmath>
#include <map>
#include <sstream>

namespace movedepth {

YamlFields::YamlFields(YAML::Node node, std::string file, std::string prefix)
    : node_(std::move(node)), file_(std::move(file)), prefix_(std::move(prefix)) {}

Result<YAML::Node> YamlFields::Lookup(const std::string& key, bool required) {
  known_.insert(key);
  const YAML::Node& map = node_;  // const lookup: never inserts the key
  YAML::Node n = map.IsMap() ? map[key] : YAML::Node(YAML::NodeType::Undefined);
  if (!n.IsDefined() || n.IsNull()) {
    if (required) return NotFound(file_ + ": key '" + Path(key) + "' is required");
    return YAML::Node(YAML::NodeType::Undefined);
  }
  return n;
}

namespace {
template <typename T>
Status ReadScalar(const YAML::Node& n, const std::string& where, const char* type, T* out) {
  if (!n.IsScalar()) return InvalidArgument(where + " must be a " + type);
  try {
    *out = n.as<T>();
  } catch (const YAML::Exception&) {
    return InvalidArgument(where + " = '" + n.Scalar() + "' is not a " + type);
  }
  return Status::Ok();
}
}  // namespace

Status YamlFields::Double(const std::string& key, double* out, double lo, double hi,
                          bool required) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node n, Lookup(key, required));
  if (!n.IsDefined()) return Status::Ok();
  const std::string where = file_ + ": key '" + Path(key) + "'";
  double v = 0;
  MOVEDEPTH_RETURN_IF_ERROR(ReadScalar(n, where, "number", &v));
  if (!std::isfinite(v) || v < lo || v > hi) {
    std::ostringstream s;
    s << where << " = " << n.Scalar() << " is out of range [" << lo << ", " << hi << "]";
    return InvalidArgument(s.str());
  }
  *out = v;
  return Status::Ok();
}

Status YamlFields::Int(const std::string& key, int* out, int lo, int hi, bool required) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node n, Lookup(key, required));
  if (!n.IsDefined()) return Status::Ok();
  const std::string where = file_ + ": key '" + Path(key) + "'";
  long long v = 0;
  MOVEDEPTH_RETURN_IF_ERROR(ReadScalar(n, where, "whole number", &v));
  if (v < lo || v > hi) {
    return InvalidArgument(where + " = " + n.Scalar() + " is out of range [" + std::to_string(lo) +
                           ", " + std::to_string(hi) + "]");
  }
  *out = static_cast<int>(v);
  return Status::Ok();
}

Status YamlFields::Bool(const std::string& key, bool* out) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node n, Lookup(key, false));
  if (!n.IsDefined()) return Status::Ok();
  return ReadScalar(n, file_ + ": key '" + Path(key) + "'", "boolean (true/false)", out);
}

Status YamlFields::String(const std::string& key, std::string* out,
                          const std::vector<std::string>& allowed, bool required) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node n, Lookup(key, required));
  if (!n.IsDefined()) return Status::Ok();
  const std::string where = file_ + ": key '" + Path(key) + "'";
  std::string v;
  MOVEDEPTH_RETURN_IF_ERROR(ReadScalar(n, where, "string", &v));
  if (!allowed.empty()) {
    bool found = false;
    std::string list;
    for (const std::string& a : allowed) {
      found = found || a == v;
      list += (list.empty() ? "" : " | ") + a;
    }
    if (!found) return InvalidArgument(where + " = '" + v + "' is not one of " + list);
  }
  *out = v;
  return Status::Ok();
}

Result<YamlFields> YamlFields::Child(const std::string& key) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node n, Lookup(key, false));
  if (n.IsDefined() && !n.IsMap()) {
    return InvalidArgument(file_ + ": key '" + Path(key) + "' must be a mapping");
  }
  return YamlFields(n.IsDefined() ? n : YAML::Node(YAML::NodeType::Map), file_, Path(key));
}

Result<std::vector<YamlFields>> YamlFields::List(const std::string& key) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node n, Lookup(key, false));
  std::vector<YamlFields> out;
  if (!n.IsDefined()) return out;
  if (!n.IsSequence()) return InvalidArgument(file_ + ": key '" + Path(key) + "' must be a list");
  for (size_t i = 0; i < n.size(); ++i) {
    const std::string name = Path(key) + "[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) return InvalidArgument(file_ + ": '" + name + "' must be a mapping");
    out.emplace_back(n[i], file_, name);
  }
  return out;
}

Status YamlFields::CheckNoUnknownKeys() const {
  if (!node_.IsMap()) return Status::Ok();
  std::map<std::string, int> first_line;
  for (const auto& kv : node_) {
    // A complex key ("? [a, b]" or a mapping) would throw from as<string>.
    if (!kv.first.IsScalar()) {
      const int line = kv.first.Mark().line;
      return InvalidArgument(file_ + (line >= 0 ? ":" + std::to_string(line + 1) : std::string()) + ": " +
                             (prefix_.empty() ? std::string("a key") : "a key under '" + prefix_ + "'") +
                             " is not a plain name");
    }
    const std::string key = kv.first.Scalar();
    if (!known_.count(key)) return InvalidArgument(file_ + ": unknown key '" + Path(key) + "'");
    // yaml-cpp keeps both entries of a repeated key and a lookup sees only one: which value the
    // user meant is unknowable, so a repeated key is an error naming both lines.
    const int line = kv.first.Mark().line + 1;
    const auto [it, inserted] = first_line.emplace(key, line);
    if (!inserted) {
      return InvalidArgument(file_ + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": key '" + Path(key) +
                             "' is given twice" +
                             (it->second > 0 ? " (first on line " + std::to_string(it->second) + ")" : std::string()));
    }
  }
  return Status::Ok();
}

Result<YAML::Node> LoadYamlFile(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return NotFound(path + ": cannot open YAML file");
  } catch (const YAML::ParserException& e) {
    return ParseError(path + ":" + std::to_string(e.mark.line + 1) + ": YAML syntax error: " + e.msg);
  }
  if (!root.IsMap()) return ParseError(path + ": top level must be a mapping of keys");
  return root;
}

}  // namespace movedepth
