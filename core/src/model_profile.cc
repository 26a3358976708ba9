#include "movedepth/core/model_profile.h"

#include <cmath>

#include "movedepth/core/yaml_fields.h"

namespace movedepth {

Status ModelProfile::Validate(const std::string& where) const {
  auto bad = [&](const std::string& key, const std::string& why) {
    return InvalidArgument(where + ": key '" + key + "' " + why);
  };
  if (width % 32 || height % 32 || width < 64 || height < 64) {
    return bad("width/height", "must be multiples of 32 and at least 64 (got " + std::to_string(width) +
                                   "x" + std::to_string(height) + ")");
  }
  if (resnet_layers != 18 && resnet_layers != 50) return bad("resnet_layers", "must be 18 or 50");
  if (num_bins < 8 || num_bins % 8) return bad("num_bins", "must be a multiple of 8 (the 3-D UNet halves D three times)");
  if (fpn_base < 2 || (4 * fpn_base) % num_groups) return bad("num_groups", "must divide the 4*fpn_base matching channels");
  if (!(min_depth > 0 && max_depth > min_depth)) return bad("min_depth/max_depth", "need 0 < min < max");
  if (!IsValidDisparityLinearAbove(disparity_linear_above)) {
    return bad("disparity_linear_above", "must be 0 (the sigmoid) or in (0.5, 1)");
  }
  if (!(s_max > 0 && s_max < 1)) return bad("s_max", "must be in (0, 1)");
  return Status::Ok();
}

Result<ModelProfile> BuiltinModelProfile(const std::string& name) {
  ModelProfile p;
  p.name = name;
  if (name == "paper") return p;
  if (name == "official") {
    p.velocity_rule = VelocityRule::kOfficial;
    p.strided_grouping = true;
    p.legacy_reversed_bins = true;
    p.one_source_weighting = true;
    p.legacy_intrinsics = true;
    return p;
  }
  if (name == "lite") {
    p.width = 320;
    p.height = 96;
    p.encoder_width = 0.375;
    p.decoder_width = 0.5;
    p.num_bins = 16;
    p.num_groups = 8;
    p.reg3d_base = 8;
    return p;
  }
  return InvalidArgument("unknown model profile '" + name + "' (official | paper | lite)");
}

namespace {
Result<ModelProfile> ProfileFromNode(const YAML::Node& root, const std::string& path) {
  YamlFields f(root, path);
  std::string base = "paper";
  MOVEDEPTH_RETURN_IF_ERROR(f.String("base", &base, {"official", "paper", "lite"}, true));
  MOVEDEPTH_ASSIGN_OR_RETURN(ModelProfile p, BuiltinModelProfile(base));
  MOVEDEPTH_RETURN_IF_ERROR(f.String("name", &p.name, {}));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("width", &p.width, 64, 4096));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("height", &p.height, 64, 4096));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("resnet_layers", &p.resnet_layers, 18, 50));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("encoder_width", &p.encoder_width, 0.0625, 4));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("decoder_width", &p.decoder_width, 0.0625, 4));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("num_bins", &p.num_bins, 8, 256));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("num_groups", &p.num_groups, 1, 256));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("fpn_base", &p.fpn_base, 2, 64));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("reg3d_base", &p.reg3d_base, 2, 64));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("strided_grouping", &p.strided_grouping));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("legacy_reversed_bins", &p.legacy_reversed_bins));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("one_source_weighting", &p.one_source_weighting));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("legacy_intrinsics", &p.legacy_intrinsics));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("min_depth", &p.min_depth, 1e-6, 1e6));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("max_depth", &p.max_depth, 1e-6, 1e6));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("disparity_linear_above", &p.disparity_linear_above, 0, 0.999));
  std::string rule = p.velocity_rule == VelocityRule::kOfficial ? "official" : "paper";
  MOVEDEPTH_RETURN_IF_ERROR(f.String("velocity_rule", &rule, {"official", "paper"}));
  p.velocity_rule = rule == "official" ? VelocityRule::kOfficial : VelocityRule::kPaper;
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("depth_bin_fac", &p.depth_bin_fac, 0, 10));
  double z_scale = -1;  // legacy key (checkpoints before the two were one constant)
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("z_scale", &z_scale, 1e-6, 1e6));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("beta", &p.beta, 0, 10));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("s_max", &p.s_max, 1e-3, 0.999999));
  const double before = p.velocity_ratio;
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("velocity_ratio", &p.velocity_ratio, 1e-6, 1e6));
  if (z_scale > 0) {
    const bool ratio_given = p.velocity_ratio != before || root["velocity_ratio"].IsDefined();
    if (ratio_given && std::abs(z_scale - p.velocity_ratio) > 1e-9 * p.velocity_ratio) {
      return InvalidArgument(path + ": z_scale (" + std::to_string(z_scale) + ") and velocity_ratio (" +
                             std::to_string(p.velocity_ratio) +
                             ") differ: they are one constant, metres per network unit (write velocity_ratio only)");
    }
    p.velocity_ratio = z_scale;
  }
  MOVEDEPTH_RETURN_IF_ERROR(f.CheckNoUnknownKeys());
  MOVEDEPTH_RETURN_IF_ERROR(p.Validate(path));
  return p;
}
}  // namespace

Result<ModelProfile> LoadModelProfile(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node root, LoadYamlFile(path));
  return ProfileFromNode(root, path);
}

Result<ModelProfile> ParseModelProfile(const std::string& text, const std::string& where) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return ParseError(where + ": profile YAML does not parse: " + e.msg);
  }
  if (!root.IsMap()) return ParseError(where + ": profile must be a mapping");
  return ProfileFromNode(root, where);
}

std::string ModelProfileToYaml(const ModelProfile& p) {
  YAML::Emitter e;
  e.SetDoublePrecision(12);
  e << YAML::BeginMap;
  e << YAML::Key << "base" << YAML::Value
    << (p.velocity_rule == VelocityRule::kOfficial && p.legacy_reversed_bins ? "official" : "paper");
  e << YAML::Key << "name" << YAML::Value << p.name;
  e << YAML::Key << "width" << YAML::Value << p.width;
  e << YAML::Key << "height" << YAML::Value << p.height;
  e << YAML::Key << "resnet_layers" << YAML::Value << p.resnet_layers;
  e << YAML::Key << "encoder_width" << YAML::Value << p.encoder_width;
  e << YAML::Key << "decoder_width" << YAML::Value << p.decoder_width;
  e << YAML::Key << "num_bins" << YAML::Value << p.num_bins;
  e << YAML::Key << "num_groups" << YAML::Value << p.num_groups;
  e << YAML::Key << "fpn_base" << YAML::Value << p.fpn_base;
  e << YAML::Key << "reg3d_base" << YAML::Value << p.reg3d_base;
  e << YAML::Key << "strided_grouping" << YAML::Value << p.strided_grouping;
  e << YAML::Key << "legacy_reversed_bins" << YAML::Value << p.legacy_reversed_bins;
  e << YAML::Key << "one_source_weighting" << YAML::Value << p.one_source_weighting;
  e << YAML::Key << "legacy_intrinsics" << YAML::Value << p.legacy_intrinsics;
  e << YAML::Key << "min_depth" << YAML::Value << p.min_depth;
  e << YAML::Key << "max_depth" << YAML::Value << p.max_depth;
  if (p.disparity_linear_above > 0) {  // written only when set: older readers parse the rest
    e << YAML::Key << "disparity_linear_above" << YAML::Value << p.disparity_linear_above;
  }
  e << YAML::Key << "velocity_rule" << YAML::Value
    << (p.velocity_rule == VelocityRule::kOfficial ? "official" : "paper");
  e << YAML::Key << "depth_bin_fac" << YAML::Value << p.depth_bin_fac;
  e << YAML::Key << "beta" << YAML::Value << p.beta;
  e << YAML::Key << "s_max" << YAML::Value << p.s_max;
  e << YAML::Key << "velocity_ratio" << YAML::Value << p.velocity_ratio;
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

IntrinsicsRule ProfileIntrinsicsRule(const ModelProfile& p) {
  return p.legacy_intrinsics ? IntrinsicsRule::kLegacyScaling : IntrinsicsRule::kPixelCentre;
}

Intrinsics NetworkIntrinsics(const Intrinsics& k, const ModelProfile& p) {
  return ResizedIntrinsics(k, p.width, p.height, ProfileIntrinsicsRule(p));
}

Intrinsics CostVolumeIntrinsics(const Intrinsics& k, const ModelProfile& p) {
  return ResizedIntrinsics(NetworkIntrinsics(k, p), p.width / 4, p.height / 4, ProfileIntrinsicsRule(p));
}

}  // namespace movedepth
