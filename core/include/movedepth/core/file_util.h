// File output that never leaves a partial file under the final name, and the KITTI 16-bit depth
// PNG convention.
//
// Atomic writes go to "<path>.tmp.<pid>" in the same folder and are renamed over `path` only after
// every byte was written and flushed; on failure the temporary is removed.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "movedepth/core/status.h"

namespace movedepth {

Status WriteFileAtomically(const std::string& path, const std::string& bytes);

// The whole file's bytes; NotFound / IoError naming the file when it is missing or unreadable.
Result<std::string> ReadFileBytes(const std::string& path);

// Encodes by the extension of `path` (.png, .jpg, ...) and writes atomically.
Status WriteImageAtomically(const std::string& path, const cv::Mat& image);

// Depth PNG (KITTI depth-benchmark convention): uint16 = round(depth_m * 256), 0 = no depth;
// depths beyond 255.996 m saturate. `depth_m` is CV_32F, metres.
Status WriteDepthPng(const std::string& path, const cv::Mat& depth_m);
// Returns CV_32F metres (0 where the PNG holds 0). Fails on a non-16-bit or unreadable file.
Result<cv::Mat> ReadDepthPng(const std::string& path);

// Values in [0, 1] (e.g. the uncertainty U) as a uint16 PNG: round(v * 65535), clamped.
Status WriteUnitPng(const std::string& path, const cv::Mat& values);
// Returns CV_32F in [0, 1]. Fails, naming the file, if missing, undecodable or not 16-bit.
Result<cv::Mat> ReadUnitPng(const std::string& path);

// Reads an 8-bit colour image (BGR). Fails, naming the file, if missing or undecodable.
Result<cv::Mat> ReadColorImage(const std::string& path);

bool FileExists(const std::string& path);
bool IsDirectory(const std::string& path);
// The extension of the file name with its dot, lower-cased: "a/B.PLY" -> ".ply"; "" if none.
std::string LowercaseExtension(const std::string& path);

}  // namespace movedepth
