// `movedepth info`: what an input is, as the loaders see it.
#include <cmath>
#include <iomanip>

#include <vector>

#include "movedepth/apps/commands.h"
#include "movedepth/core/frame_source.h"
#include "movedepth/core/progress.h"
#include "movedepth/core/sources.h"
#include "movedepth/mapping/alignment.h"

namespace movedepth {

Status RunInfo(const InfoOptions& o, std::ostream& out) {
  FrameSourceOptions so;
  so.path = o.input;
  MOVEDEPTH_ASSIGN_OR_RETURN(so.kind, ParseSourceKind(o.kind));
  so.calib_path = o.calib;
  so.camera = o.camera;
  MOVEDEPTH_ASSIGN_OR_RETURN(std::unique_ptr<FrameSource> source, OpenFrameSource(so));
  out << std::setprecision(6) << std::fixed;
  out << "kind:        " << SourceKindName(source->kind()) << "\n";
  out << "path:        " << source->path() << "\n";
  out << "frames:      " << source->NumFrames() << "\n";
  out << "intrinsics:  " << source->intrinsics().ToString() << "\n";
  std::vector<Pose3> gt;
  for (int i = 0; i < source->NumFrames(); ++i) {
    if (auto p = source->GroundTruthWorldFromCam(i)) gt.push_back(*p);
  }
  if (!gt.empty()) {
    out << "gt poses:    " << gt.size() << ", path length " << PathLengthM(gt) << " m\n";
  }
  if (auto* raw = dynamic_cast<KittiRawSource*>(source.get())) {
    out << "camera:      " << raw->camera() << "\n";
    out << "oxts:        " << (raw->has_oxts() ? "yes" : "no") << "\n";
  }
  if (o.decode) {
    Progress progress("decode", source->NumFrames());
    double t0 = 0, t1 = 0;
    int good = 0;
    std::vector<std::string> bad;  // every frame that fails, not only the first
    for (int i = 0; i < source->NumFrames(); ++i) {
      Result<Frame> f = source->Read(i);
      if (!f.ok()) {
        if (f.status().code() == StatusCode::kOutOfRange) {
          bad.push_back("the input ends at frame " + std::to_string(i) + ": " + f.status().message());
          break;
        }
        bad.push_back(f.status().message());
        continue;
      }
      if (good == 0) t0 = f->timestamp_s;
      t1 = f->timestamp_s;
      ++good;
      progress.Update(i + 1);
    }
    progress.Finish();
    if (good > 1) out << "frame step:  " << (t1 - t0) / (good - 1) << " s (mean)\n";
    if (bad.empty()) {
      out << "decoded:     all frames OK\n";
    } else {
      out << "decoded:     " << good << " frames OK, " << bad.size() << " failed:\n";
      for (const std::string& b : bad) out << "  " << b << "\n";
      return InvalidArgument(o.input + ": " + std::to_string(bad.size()) + " frame(s) cannot be decoded (listed above)");
    }
  }
  return Status::Ok();
}

}  // namespace movedepth
