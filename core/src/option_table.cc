#include "movedepth/core/option_table.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "movedepth/core/yaml_fields.h"

namespace movedepth {
namespace {

std::pair<std::string, std::string> SplitPath(const std::string& path) {
  const size_t dot = path.find('.');
  if (dot == std::string::npos) return {"", path};
  return {path.substr(0, dot), path.substr(dot + 1)};
}

}  // namespace

void OptionTable::Add(const std::string& path, std::string help, std::function<Status(YamlFields&)> read,
                      std::function<void(YAML::Emitter&)> emit) {
  auto [section, key] = SplitPath(path);
  entries_.push_back({section, key, std::move(help), std::move(read), std::move(emit), ""});
}

void OptionTable::AddDouble(const std::string& path, double* f, double lo, double hi, std::string help) {
  const std::string key = SplitPath(path).second;
  Add(path, std::move(help), [=](YamlFields& y) { return y.Double(key, f, lo, hi); },
      [f](YAML::Emitter& e) { e << *f; });
}

void OptionTable::AddInt(const std::string& path, int* f, int lo, int hi, std::string help) {
  const std::string key = SplitPath(path).second;
  Add(path, std::move(help), [=](YamlFields& y) { return y.Int(key, f, lo, hi); },
      [f](YAML::Emitter& e) { e << *f; });
}

void OptionTable::AddBool(const std::string& path, bool* f, std::string help) {
  const std::string key = SplitPath(path).second;
  Add(path, std::move(help), [=](YamlFields& y) { return y.Bool(key, f); }, [f](YAML::Emitter& e) { e << *f; });
}

void OptionTable::AddString(const std::string& path, std::string* f, std::vector<std::string> allowed,
                            std::string help) {
  const std::string key = SplitPath(path).second;
  Add(path, std::move(help), [=](YamlFields& y) { return y.String(key, f, allowed); },
      [f](YAML::Emitter& e) { e << *f; });
}

void OptionTable::AddEnumImpl(const std::string& path, std::vector<std::string> names, std::function<int()> get,
                              std::function<void(int)> set, std::string help) {
  const std::string key = SplitPath(path).second;
  Add(
      path, std::move(help),
      [=](YamlFields& y) -> Status {
        std::string v = names[static_cast<size_t>(get())];
        MOVEDEPTH_RETURN_IF_ERROR(y.String(key, &v, names));
        const auto it = std::find(names.begin(), names.end(), v);
        MOVEDEPTH_CHECK(it != names.end());  // YamlFields::String checked it against `names`
        set(static_cast<int>(it - names.begin()));
        return Status::Ok();
      },
      [=](YAML::Emitter& e) { e << names[static_cast<size_t>(get())]; });
}

void OptionTable::AddRemoved(const std::string& path, std::string why) {
  auto [section, key] = SplitPath(path);
  entries_.push_back({section, key, "", nullptr, nullptr, std::move(why)});
}

std::vector<std::string> OptionTable::Paths() const {
  std::vector<std::string> out;
  for (const Entry& e : entries_) {
    if (e.removed_why.empty()) out.push_back(e.section.empty() ? e.key : e.section + "." + e.key);
  }
  return out;
}

const OptionTable::Entry* OptionTable::Find(const std::string& path) const {
  auto [section, key] = SplitPath(path);
  for (const Entry& e : entries_) {
    if (e.section == section && e.key == key) return &e;
  }
  return nullptr;
}

Status OptionTable::Load(const YAML::Node& root, const std::string& source) {
  if (!root.IsDefined() || root.IsNull()) return Status::Ok();
  if (!root.IsMap()) return ParseError(source + ": top level must be a mapping of keys");
  YamlFields top(root, source);
  std::vector<std::string> sections;
  for (const Entry& e : entries_) {
    if (!e.section.empty() && std::find(sections.begin(), sections.end(), e.section) == sections.end()) {
      sections.push_back(e.section);
    }
  }
  auto read_entries = [&](YamlFields& fields, const std::string& section) -> Status {
    for (const Entry& e : entries_) {
      if (e.section != section) continue;
      if (!e.removed_why.empty()) {
        const YAML::Node& croot = root;
        const YAML::Node node = section.empty() ? croot : croot[section];
        const YAML::Node& cnode = node;
        if (node.IsDefined() && node.IsMap() && cnode[e.key].IsDefined()) {
          return InvalidArgument(source + ": key '" + fields.Path(e.key) + "' was removed: " + e.removed_why);
        }
        fields.MarkKnown(e.key);
        continue;
      }
      MOVEDEPTH_RETURN_IF_ERROR(e.read(fields));
    }
    return fields.CheckNoUnknownKeys();
  };
  for (const std::string& s : sections) {
    MOVEDEPTH_ASSIGN_OR_RETURN(YamlFields child, top.Child(s));
    MOVEDEPTH_RETURN_IF_ERROR(read_entries(child, s));
  }
  return read_entries(top, "");
}

Status OptionTable::LoadFile(const std::string& path) {
  std::ifstream probe(path);
  if (!probe) return NotFound(path + ": cannot open YAML file");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::ParserException& e) {
    return ParseError(path + ":" + std::to_string(e.mark.line + 1) + ": YAML syntax error: " + e.msg);
  } catch (const YAML::Exception& e) {
    return ParseError(path + ": cannot read YAML file: " + e.what());
  }
  return Load(root, path);
}

Status OptionTable::Set(const std::string& path, const std::string& value, const std::string& source) {
  const Entry* e = Find(path);
  if (!e) return InvalidArgument(source + ": unknown option '" + path + "'");
  if (!e->removed_why.empty()) return InvalidArgument(source + ": option '" + path + "' was removed: " + e->removed_why);
  YAML::Node scalar;
  try {
    scalar = YAML::Load(value);
  } catch (const YAML::Exception&) {
    scalar = YAML::Node(value);
  }
  if (!scalar.IsScalar()) scalar = YAML::Node(value);  // "[1" or "{": keep the text as given
  if (value.empty()) scalar = YAML::Node(std::string());
  YAML::Node root(YAML::NodeType::Map);
  if (e->section.empty()) {
    root[e->key] = scalar;
  } else {
    root[e->section][e->key] = scalar;
  }
  YamlFields top(root, source);
  if (e->section.empty()) return e->read(top);
  MOVEDEPTH_ASSIGN_OR_RETURN(YamlFields child, top.Child(e->section));
  return e->read(child);
}

std::string OptionTable::ToYaml() const {
  YAML::Emitter out;
  out.SetDoublePrecision(10);
  out << YAML::BeginMap;
  std::vector<std::string> done;
  auto emit_value = [&](const Entry& e) {
    out << YAML::Key << e.key << YAML::Value;
    e.emit(out);
    if (!e.help.empty()) out << YAML::Comment(e.help);
  };
  for (const Entry& first : entries_) {
    if (!first.removed_why.empty()) continue;
    if (first.section.empty()) {
      emit_value(first);
      continue;
    }
    if (std::find(done.begin(), done.end(), first.section) != done.end()) continue;
    done.push_back(first.section);
    out << YAML::Key << first.section << YAML::Value << YAML::BeginMap;
    for (const Entry& e : entries_) {
      if (e.section == first.section && e.removed_why.empty()) emit_value(e);
    }
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace movedepth
