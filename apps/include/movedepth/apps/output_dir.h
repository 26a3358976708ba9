// Output folders of the commands: refusing to mix a new run into an old one, checking that the
// folder is writable before any work starts.
#pragma once

#include <string>

#include "movedepth/core/status.h"

namespace movedepth {

// Creates `dir` (and parents). A non-empty `dir` is an error unless `overwrite`, in which case the
// files this project writes there are replaced as they are rewritten. Fails when `dir` cannot be
// written.
Status PrepareOutputDir(const std::string& dir, bool overwrite);

// An output file: an existing `path` is an error unless `overwrite`; its parent folder is created.
Status PrepareOutputFile(const std::string& path, bool overwrite);

// "000042.png": the per-frame file names of an output folder (depth/, uncertainty/, frames).
std::string FrameFileName(int index, const char* ext);

}  // namespace movedepth
