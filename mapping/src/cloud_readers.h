// Internal: the PLY reader and the PCD header check behind ReadPly / ReadPcd (fusion.h).
//
// PCL's PLY reader aborts on malformed input (asserts on short data) and its PCD reader crashes on
// an empty file or a mangled header (found by tests/fuzz), so both formats are read here, strictly,
// with every count checked against the file size before anything is allocated.
#pragma once

#include <string>
#include <vector>

#include "movedepth/core/map_point.h"
#include "movedepth/core/status.h"

namespace movedepth::internal {

// ascii, binary_little_endian and binary_big_endian; colour from red/green/blue (or diffuse_*),
// confidence from `confidence`, other properties and elements (faces, lists) skipped. Vertices
// with a non-finite coordinate are dropped. Errors name the file, the header line or the element
// and row.
Result<std::vector<MapPoint>> ReadPlyPoints(const std::string& path);

// PCD v0.7: the header (VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA)
// checked line by line and against the file size, then DATA ascii, binary or binary_compressed
// (LZF); x, y, z (any numeric type), colour from a packed `rgb`/`rgba` field, `confidence`; other
// fields skipped; non-finite points dropped. Errors name the file and the line or point.
Result<std::vector<MapPoint>> ReadPcdPoints(const std::string& path);

}  // namespace movedepth::internal
