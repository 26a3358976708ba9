#include "movedepth/apps/output_layout.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "movedepth/apps/output_dir.h"
#include "summary_schema.h"

namespace movedepth {

std::vector<std::string> ReconstructLayout::OwnedEntries() const {
  return {dir_ + "/depth",  dir_ + "/uncertainty", VideosDir(),       AdaptDir(),        FramesCsv(),
          TrajectoryKitti(), TrajectoryTum(),      MapPly(),          MapPcd(),          Summary(),
          ConfigEffective(), RunLog(),             RunLogPartial()};
}

Status ReconstructLayout::Create(bool overwrite) const {
  MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputDir(dir_, overwrite));
  if (overwrite) {
    for (const std::string& e : OwnedEntries()) {
      std::error_code ec;
      std::filesystem::remove_all(e, ec);
      if (ec) return IoError(e + ": cannot remove the earlier run's output (" + ec.message() + ")");
    }
  }
  for (const std::string& sub : {dir_ + "/depth", dir_ + "/uncertainty", VideosDir()}) {
    std::error_code ec;
    std::filesystem::create_directories(sub, ec);
    if (ec) return IoError(sub + ": cannot create folder (" + ec.message() + ")");
  }
  return Status::Ok();
}

std::string ReconstructLayout::DepthPng(int frame) const { return dir_ + "/depth/" + FrameFileName(frame, "png"); }
std::string ReconstructLayout::UncertaintyPng(int frame) const {
  return dir_ + "/uncertainty/" + FrameFileName(frame, "png");
}

nlohmann::json SummaryInputToJson(const SummaryInput& in) {
  return {{"path", in.path}, {"kind", SourceKindName(in.kind)}, {"calib", in.calib},
          {"camera", in.camera}, {"description", in.description}};
}

Result<SummaryInput> ReadSummaryInput(const ReconstructLayout& layout) {
  const std::string path = layout.Summary();
  std::ifstream f(path);
  if (!f) return NotFound(path + ": not found (is " + layout.dir() + " a reconstruct output folder?)");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(f);
  } catch (const std::exception& e) {
    return ParseError(path + ": not valid JSON (" + e.what() + ")");
  }
  SummaryInput out;
  std::string kind;
  try {
    if (!j.is_object() || !j.contains("source_indices") || !j.contains("input")) {
      return ParseError(path + ": no input or source_indices (written by an older movedepth?)");
    }
    out.source_indices = j.at("source_indices").get<std::vector<int>>();
    const auto& in = j.at("input");
    out.path = in.value("path", "");
    out.calib = in.value("calib", "");
    out.camera = in.value("camera", 2);
    out.description = in.value("description", "");
    kind = in.value("kind", "auto");
    out.fps = j.value("fps", 10.0);
  } catch (const std::exception& e) {
    return ParseError(path + ": malformed input, source_indices or fps (" + e.what() + ")");
  }
  Result<SourceKind> k = ParseSourceKind(kind);
  if (!k.ok()) return k.status().WithContext(path + ": input.kind");
  out.kind = *k;
  if (!(out.fps > 0)) return ParseError(path + ": fps must be > 0");
  return out;
}

nlohmann::json CpuToJson(const CpuInfo& c) {
  return {{"model", c.model}, {"avx2", c.avx2}, {"avx512f", c.avx512f}, {"avx512_bf16", c.avx512_bf16}};
}

}  // namespace movedepth
