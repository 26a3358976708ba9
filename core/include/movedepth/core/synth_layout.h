// The file layout of a synthetic drive (viz/synthetic_world.h writes it, evaluation reads it):
// a KITTI raw drive folder plus exact ground truth.
//
//   <drive>/image_02/data/NNNNNNNNNN.png                    colour frames (KITTI raw layout)
//   <drive>/oxts/data/NNNNNNNNNN.txt                        OXTS records (speed vf, poses)
//   <drive>/proj_depth/groundtruth/image_02/NNNNNNNNNN.png  dense depth, uint16 camera z metres*256,
//                                                           0 = none, 65535 = >= 256 m
//   <drive>/moving_masks/image_02/NNNNNNNNNN.png            255 = independently moving car
//   <drive>/synth.json                                      seed, config, per-frame truth
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "movedepth/core/status.h"

namespace movedepth::synth_layout {

inline constexpr const char* kImageDir = "image_02/data";
inline constexpr const char* kOxtsDir = "oxts/data";
inline constexpr const char* kDenseDepthDir = "proj_depth/groundtruth/image_02";
inline constexpr const char* kMovingMaskDir = "moving_masks/image_02";
inline constexpr const char* kMetadata = "synth.json";

// "0000000042.png": the per-frame file name (KITTI's ten digits).
std::string FrameName(int index, const char* ext = "png");

inline std::string DenseDepthPath(const std::string& drive, int index) {
  return drive + "/" + kDenseDepthDir + "/" + FrameName(index);
}
inline std::string MovingMaskPath(const std::string& drive, int index) {
  return drive + "/" + kMovingMaskDir + "/" + FrameName(index);
}
inline std::string MetadataPath(const std::string& drive) { return drive + "/" + kMetadata; }

// The moving-car mask of frame `index` (its file number): CV_8U, 255 = an independently moving
// car, 0 elsewhere; an empty Mat where the drive has no mask file. Errors: a mask that cannot be
// decoded (the message names the file).
Result<cv::Mat> ReadMovingMask(const std::string& drive, int index);

}  // namespace movedepth::synth_layout
