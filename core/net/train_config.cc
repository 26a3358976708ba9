#include <cstdlib>
#include <yaml-cpp/yaml.h>

#include "movedepth/net/training.h"
#include "movedepth/core/yaml_fields.h"

namespace movedepth {

Result<TrainConfig> LoadTrainConfig(const std::string& path) {
  MOVEDEPTH_ASSIGN_OR_RETURN(YAML::Node root, LoadYamlFile(path));
  YamlFields f(root, path);
  TrainConfig c;
  MOVEDEPTH_RETURN_IF_ERROR(f.String("profile", &c.profile, {}));
  MOVEDEPTH_RETURN_IF_ERROR(f.String("init_weights", &c.init_weights, {}));
  f.MarkKnown("sequences");
  {
    // `sequences` is a list of folder names (relative to the config file's folder or absolute).
    YAML::Node seq = root["sequences"];
    if (seq.IsDefined() && !seq.IsNull()) {
      if (!seq.IsSequence()) return InvalidArgument(path + ": key 'sequences' must be a list of folders");
      for (size_t i = 0; i < seq.size(); ++i) {
        if (!seq[i].IsScalar()) return InvalidArgument(path + ": 'sequences[" + std::to_string(i) + "]' must be a folder");
        c.sequences.push_back(seq[i].as<std::string>());
      }
    }
  }
  MOVEDEPTH_RETURN_IF_ERROR(f.String("split_file", &c.split_file, {}));
  MOVEDEPTH_RETURN_IF_ERROR(f.String("split_root", &c.split_root, {}));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("camera", &c.camera, 0, 3));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("batch_size", &c.batch_size, 1, 1024));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("steps", &c.steps, 1, 100000000));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("learning_rate", &c.learning_rate, 1e-9, 1.0));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("lr_step", &c.lr_step, 1, 100000000));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("lr_gamma", &c.lr_gamma, 1e-6, 1.0));
  int seed = static_cast<int>(c.seed);
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("seed", &seed, 0, 2000000000));
  c.seed = static_cast<uint64_t>(seed);
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("threads", &c.threads, 0, 1024));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("loader_threads", &c.loader_threads, 1, 64));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("prefetch", &c.prefetch));
  MOVEDEPTH_RETURN_IF_ERROR(f.String("device", &c.device, {"cpu", "cuda"}));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("color_jitter_prob", &c.color_jitter_prob, 0, 1));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("shared_color_jitter", &c.shared_color_jitter));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("flip_prob", &c.flip_prob, 0, 1));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("ssim_weight", &c.ssim_weight, 0, 1));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("smoothness_weight", &c.smoothness_weight, 0, 10));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("mask_loss", &c.mask_loss));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("fuse_ssim", &c.fuse_ssim));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("mono_loss_scales", &c.mono_loss_scales, 1, 4));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("velocity_warmup_steps", &c.velocity_warmup_steps, 0, 100000000));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("max_frame_gap", &c.max_frame_gap, 1, 100));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("wide_sources", &c.wide_sources));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("wide_sources_below_px", &c.wide_sources_below_px, 0.0, 1000.0));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("velocity_weight", &c.velocity_weight, 0.0, 100.0));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("pose_consistency_weight", &c.pose_consistency_weight, 0.0, 100.0));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("pose_supervision_weight", &c.pose_supervision_weight, 0.0, 100.0));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("pose_supervision_max_gap", &c.pose_supervision_max_gap, 0, 100));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("pose_supervision_min_gap", &c.pose_supervision_min_gap, 0, 100));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("pose_supervision_reversed", &c.pose_supervision_reversed));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("pose_supervision_rotation_weight", &c.pose_supervision_rotation_weight, 0.0, 1000.0));
  MOVEDEPTH_RETURN_IF_ERROR(
      f.Double("pose_supervision_translation_weight", &c.pose_supervision_translation_weight, 0.0, 1000.0));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("pose_only", &c.pose_only));
  MOVEDEPTH_RETURN_IF_ERROR(f.Double("mvs_depth_supervision_weight", &c.mvs_depth_supervision_weight, 0.0, 100.0));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("mvs_only", &c.mvs_only));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("pose_photometric_only", &c.pose_photometric_only));
  MOVEDEPTH_RETURN_IF_ERROR(f.Bool("sync_batch_norm", &c.sync_batch_norm));
  MOVEDEPTH_RETURN_IF_ERROR(f.String("optimizer", &c.optimizer, {"adam", "sgd"}));
  MOVEDEPTH_RETURN_IF_ERROR(f.String("precision", &c.precision, {"float32", "float64"}));
  MOVEDEPTH_RETURN_IF_ERROR(f.String("out_dir", &c.out_dir, {}));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("checkpoint_every", &c.checkpoint_every, 1, 100000000));
  MOVEDEPTH_RETURN_IF_ERROR(f.Int("log_every", &c.log_every, 1, 100000000));
  MOVEDEPTH_RETURN_IF_ERROR(f.CheckNoUnknownKeys());
  if (c.sequences.empty() && c.split_file.empty()) {
    return InvalidArgument(path + ": key 'sequences' (or 'split_file') is required: no training data");
  }
  if (c.pose_only && c.pose_supervision_weight <= 0) {
    return InvalidArgument(path + ": key 'pose_only' trains PoseNet on the pose supervision alone; set "
                                  "'pose_supervision_weight' > 0");
  }
  if (c.pose_supervision_min_gap > c.pose_supervision_max_gap) {
    return InvalidArgument(path + ": key 'pose_supervision_min_gap' (" + std::to_string(c.pose_supervision_min_gap) +
                           ") exceeds 'pose_supervision_max_gap' (" + std::to_string(c.pose_supervision_max_gap) + ")");
  }
  if (c.pose_only && c.mvs_only) {
    return InvalidArgument(path + ": keys 'pose_only' and 'mvs_only' exclude each other (each trains one branch alone)");
  }
  if (c.pose_photometric_only && (c.pose_only || c.mvs_only)) {
    const std::string other = c.pose_only ? "pose_only" : "mvs_only";
    return InvalidArgument(path + ": key 'pose_photometric_only' excludes '" + other + "' (each trains one branch alone)");
  }
  if (c.wide_sources_below_px > 0 && !c.wide_sources) {
    return InvalidArgument(path + ": key 'wide_sources_below_px' needs 'wide_sources: true'");
  }
  return c;
}

std::string TrainConfigToYaml(const TrainConfig& c) {
  YAML::Emitter e;
  e.SetDoublePrecision(10);
  e << YAML::BeginMap;
  e << YAML::Key << "profile" << YAML::Value << c.profile;
  e << YAML::Key << "sequences" << YAML::Value << YAML::BeginSeq;
  for (const std::string& s : c.sequences) e << s;
  e << YAML::EndSeq;
  e << YAML::Key << "split_file" << YAML::Value << c.split_file;
  e << YAML::Key << "split_root" << YAML::Value << c.split_root;
  e << YAML::Key << "camera" << YAML::Value << c.camera;
  e << YAML::Key << "batch_size" << YAML::Value << c.batch_size;
  e << YAML::Key << "steps" << YAML::Value << c.steps;
  e << YAML::Key << "learning_rate" << YAML::Value << c.learning_rate;
  e << YAML::Key << "lr_step" << YAML::Value << c.lr_step;
  e << YAML::Key << "lr_gamma" << YAML::Value << c.lr_gamma;
  e << YAML::Key << "seed" << YAML::Value << c.seed;
  e << YAML::Key << "threads" << YAML::Value << c.threads;
  e << YAML::Key << "loader_threads" << YAML::Value << c.loader_threads;
  e << YAML::Key << "prefetch" << YAML::Value << c.prefetch;
  e << YAML::Key << "device" << YAML::Value << c.device;
  e << YAML::Key << "color_jitter_prob" << YAML::Value << c.color_jitter_prob;
  e << YAML::Key << "shared_color_jitter" << YAML::Value << c.shared_color_jitter;
  e << YAML::Key << "flip_prob" << YAML::Value << c.flip_prob;
  e << YAML::Key << "ssim_weight" << YAML::Value << c.ssim_weight;
  e << YAML::Key << "smoothness_weight" << YAML::Value << c.smoothness_weight;
  e << YAML::Key << "mask_loss" << YAML::Value << c.mask_loss;
  e << YAML::Key << "fuse_ssim" << YAML::Value << c.fuse_ssim;
  e << YAML::Key << "mono_loss_scales" << YAML::Value << c.mono_loss_scales;
  e << YAML::Key << "velocity_warmup_steps" << YAML::Value << c.velocity_warmup_steps;
  e << YAML::Key << "max_frame_gap" << YAML::Value << c.max_frame_gap;
  e << YAML::Key << "wide_sources" << YAML::Value << c.wide_sources;
  e << YAML::Key << "wide_sources_below_px" << YAML::Value << c.wide_sources_below_px;
  e << YAML::Key << "velocity_weight" << YAML::Value << c.velocity_weight;
  e << YAML::Key << "pose_consistency_weight" << YAML::Value << c.pose_consistency_weight;
  e << YAML::Key << "pose_supervision_weight" << YAML::Value << c.pose_supervision_weight;
  e << YAML::Key << "pose_supervision_max_gap" << YAML::Value << c.pose_supervision_max_gap;
  e << YAML::Key << "pose_supervision_min_gap" << YAML::Value << c.pose_supervision_min_gap;
  e << YAML::Key << "pose_supervision_reversed" << YAML::Value << c.pose_supervision_reversed;
  e << YAML::Key << "pose_supervision_rotation_weight" << YAML::Value << c.pose_supervision_rotation_weight;
  e << YAML::Key << "pose_supervision_translation_weight" << YAML::Value << c.pose_supervision_translation_weight;
  e << YAML::Key << "pose_only" << YAML::Value << c.pose_only;
  e << YAML::Key << "mvs_depth_supervision_weight" << YAML::Value << c.mvs_depth_supervision_weight;
  e << YAML::Key << "mvs_only" << YAML::Value << c.mvs_only;
  e << YAML::Key << "pose_photometric_only" << YAML::Value << c.pose_photometric_only;
  e << YAML::Key << "sync_batch_norm" << YAML::Value << c.sync_batch_norm;
  e << YAML::Key << "optimizer" << YAML::Value << c.optimizer;
  e << YAML::Key << "precision" << YAML::Value << c.precision;
  e << YAML::Key << "out_dir" << YAML::Value << c.out_dir;
  e << YAML::Key << "init_weights" << YAML::Value << c.init_weights;
  e << YAML::Key << "checkpoint_every" << YAML::Value << c.checkpoint_every;
  e << YAML::Key << "log_every" << YAML::Value << c.log_every;
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

Result<DistributedOptions> DistributedOptionsFromEnvironment(DistributedOptions d) {
  auto integer = [](const char* name, int lo, int hi, int* out) -> Status {
    const char* v = std::getenv(name);
    if (!v || !*v) return Status::Ok();
    char* end = nullptr;
    const long x = std::strtol(v, &end, 10);
    if (*end != '\0' || x < lo || x > hi) {
      return InvalidArgument(std::string("environment variable ") + name + "='" + v + "' must be an integer in [" +
                             std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
    *out = static_cast<int>(x);
    return Status::Ok();
  };
  MOVEDEPTH_RETURN_IF_ERROR(integer("WORLD_SIZE", 1, 4096, &d.world_size));
  MOVEDEPTH_RETURN_IF_ERROR(integer("RANK", 0, 4095, &d.rank));
  const size_t colon = d.master.rfind(':');
  std::string host = colon == std::string::npos ? d.master : d.master.substr(0, colon);
  int port = colon == std::string::npos ? 29500 : std::atoi(d.master.c_str() + colon + 1);
  if (const char* a = std::getenv("MASTER_ADDR"); a && *a) host = a;
  MOVEDEPTH_RETURN_IF_ERROR(integer("MASTER_PORT", 1, 65535, &port));
  d.master = host + ":" + std::to_string(port);
  return d;
}

}  // namespace movedepth
