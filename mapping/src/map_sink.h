// Internal: destinations for a stream of map points whose count is known before the first point.
// Files are written under a temporary name (created when the sink is opened), made durable by
// Sync() and renamed into place by End(); a sink destroyed before End() removes its temporary
// file. Callers Sync() every sink before the first End(), so a late failure replaces no file.
#pragma once

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "movedepth/core/status.h"
#include "movedepth/mapping/fusion.h"

namespace movedepth {

class PointSink {
 public:
  virtual ~PointSink() = default;
  virtual Status Begin(size_t count) = 0;
  virtual Status Add(const MapPoint& p) = 0;
  virtual Status Sync() = 0;  // everything written and on disk (checks the count)
  virtual Status End() = 0;   // into place
};

// Binary PLY or PCD chosen by the extension of `path` (.ply / .pcd); other extensions fail.
Result<std::unique_ptr<PointSink>> OpenMapFileSink(const std::string& path);

// Collects into `out`; with `max_points` > 0 it keeps every k-th point, k = ceil(count / max).
std::unique_ptr<PointSink> VectorSink(std::vector<MapPoint>* out, size_t max_points = 0);

}  // namespace movedepth
