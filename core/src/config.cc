#include "movedepth/core/config.h"

#include <yaml-cpp/yaml.h>

#include "movedepth/core/file_util.h"
#include "movedepth/core/yaml_fields.h"

namespace movedepth {


Result<IntrinsicsFile> LoadIntrinsicsYaml(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node root, LoadYamlFile(path));
  YamlFields f(root, path);
  IntrinsicsFile out;
  Intrinsics& k = out.intrinsics;
  constexpr double kBig = 1e6;
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("fx", &k.fx, 1e-6, kBig, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("fy", &k.fy, 1e-6, kBig, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("cx", &k.cx, -kBig, kBig, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("cy", &k.cy, -kBig, kBig, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("width", &k.width, 1, 100000, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("height", &k.height, 1, 100000, true));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("fps", &out.fps, 1e-3, 1e4));
  MOVEDEPTH_RETURN_IF_ERROR(f.CheckNoUnknownKeys());
  return out;
}

Status WriteIntrinsicsYaml(const std::string& path, const IntrinsicsFile& file) {
  YAML::Emitter e;
  e.SetDoublePrecision(12);
  e << YAML::Comment("pinhole intrinsics of the frames as stored (pixels; pixel centres at integers)");
  e << YAML::BeginMap;
  e << YAML::Key << "fx" << YAML::Value << file.intrinsics.fx;
  e << YAML::Key << "fy" << YAML::Value << file.intrinsics.fy;
  e << YAML::Key << "cx" << YAML::Value << file.intrinsics.cx;
  e << YAML::Key << "cy" << YAML::Value << file.intrinsics.cy;
  e << YAML::Key << "width" << YAML::Value << file.intrinsics.width;
  e << YAML::Key << "height" << YAML::Value << file.intrinsics.height;
  e << YAML::Key << "fps" << YAML::Value << file.fps;
  e << YAML::EndMap;
  return WriteFileAtomically(path, std::string(e.c_str()) + "\n");
}

}  // namespace movedepth
