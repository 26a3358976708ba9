// The settings of `movedepth reconstruct` (configs/reconstruct.yaml). Its sections are the
// library option structs of the stages (OdometryOptions, FusionOptions, MapVideoOptions), bound
// once in BindReconstructConfig for YAML load, YAML emit and command-line overrides.
//
// Precedence: defaults in these structs < the YAML file < command-line overrides (`--camera`,
// `--set scale.camera_height_m=1.7`, ...). Errors name the file or flag and the dotted key.
// Cross-field checks (depth limits in order, ...) run in ValidateReconstructConfig, before any
// frame is read.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "movedepth/core/adapt_options.h"
#include "movedepth/core/depth_calibration.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/option_table.h"
#include "movedepth/core/status.h"
#include "movedepth/mapping/consistency.h"
#include "movedepth/mapping/flow_depth.h"
#include "movedepth/mapping/fusion.h"
#include "movedepth/mapping/geometric_refinement.h"
#include "movedepth/mapping/odometry.h"
#include "movedepth/viz/map_video.h"

namespace movedepth {

enum class BadFramePolicy { kStop, kSkip };

// The depth that is written (depth/*.png) and mapped: the fused depth (U mono + (1 - U) MVS, the
// paper's output) or the monocular depth alone. (A rule choosing between them by the held-out
// feature tracks picked the worse one on two synthetic drives: README, session 23.)
enum class DepthOutput { kFused, kMono };

struct InputConfig {
  SourceKind kind = SourceKind::kAuto;
  int camera = 2;             // KITTI camera index: raw 2|3, odometry 0..3
  BadFramePolicy on_bad_frame = BadFramePolicy::kStop;  // a frame that cannot be decoded
  int first_frame = 0;        // first frame index to use
  int max_frames = 0;         // 0 = all
};

struct RenderConfig {
  bool depth_video = true;    // videos/depth.mp4
  int video_height = 192;     // panel height of depth.mp4, pixels
  bool flythrough = true;     // videos/map_flythrough.mp4
  MapVideoOptions flythrough_video;  // its size, point size, camera and colouring
};

struct ReconstructConfig {
  InputConfig input;
  // Fine-tune the model on the input's own frames first (movedepth/net/adaptation.h); the adapted
  // checkpoint, its log and loss curve go into the output folder.
  bool adapt = false;
  AdaptOptions adapt_options;
  std::string speed_csv;      // user speed log "timestamp_s,speed_mps" (replaces the input's speed)
  OdometryOptions odometry;   // fallback_metres_per_unit comes from the model profile at run time
  bool geometry = true;       // feature tracks + two-view geometry refine the network's poses
  GeometricRefinementOptions geometry_options;
  // Which triangulated tracks become the adaptation's sparse depth (adapt.sparse_depth_weight).
  SparseDepthOptions sparse_depth_options;
  // The multi-view depth of a frame the geometry posed is computed again with the geometric
  // rotation and direction (at PoseNet's translation length) in its cost volume; the network runs
  // twice for those frames. Off by default (measured in the README).
  bool geometry_cost_volume = false;
  // Test-time mirroring of the depth network (EstimateOptions::flip_average): every frame's depth
  // and U are the blend of a plain and a mirrored pass; poses stay the plain pass's.
  bool flip_average = false;
  DepthOutput depth_output = DepthOutput::kFused;  // network.depth_output
  // After the front end, the written depth is corrected by the feature tracks triangulated with
  // the final poses (one curve for the whole video, core/depth_calibration.h); needs geometry.
  DepthCalibrationOptions depth_calibration;
  // depth_calibration.flow*: points from dense optical flow to the frames g = gap .. max_gap before and after,
  // triangulated with the final poses (mapping/flow_depth.h), join the tracks in the local
  // correction (not the curve, not the video's median); needs depth_calibration.local_lambda > 0.
  FlowDepthOptions flow_depth;
  FusionOptions fusion;       // threads and spill_dir are set at run time
  // Before fusion, each frame's depth is checked against its neighbours' depth maps
  // (mapping.consistency_*); pixels they do not reproduce are left out of the map. pixel_stride
  // and threads come from `fusion` and `threads` at run time.
  ConsistencyOptions consistency;
  RenderConfig render;
  int threads = 2;            // CPU threads for every compute stage
};

// Binds every key of the reconstruct YAML to `config` (which must outlive `table`).
void BindReconstructConfig(ReconstructConfig* config, OptionTable* table);

// Cross-field and library-level checks (FusionOptions, OdometryOptions, MapVideoOptions);
// `source` names where the values came from.
Status ValidateReconstructConfig(const ReconstructConfig& config, const std::string& source);

// A command-line override of one key: `source` is the flag that gave it (for messages).
struct ConfigOverride {
  std::string key, value, source;
};

// Defaults < `path` (if non-empty) < `overrides`, validated.
Result<ReconstructConfig> LoadReconstructConfig(const std::string& path,
                                                const std::vector<ConfigOverride>& overrides = {});
// Every key (the effective configuration), parseable by LoadReconstructConfig.
std::string ReconstructConfigToYaml(const ReconstructConfig& config);

}  // namespace movedepth
