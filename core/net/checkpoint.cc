#include "checkpoint.h"

#include <minizip/unzip.h>

#include <sstream>
#include <vector>

#include "movedepth/core/file_util.h"

namespace movedepth::net {

Status SaveCheckpoint(const std::string& path, MoveDepthModelImpl& model, bool half,
                      const std::string& kind, const ArchiveWriter& extra) {
  torch::serialize::OutputArchive archive;
  archive.write("format", c10::IValue(std::string("movedepth-checkpoint")));
  archive.write("version", c10::IValue(kCheckpointVersion));
  archive.write("kind", c10::IValue(kind));
  archive.write("profile", c10::IValue(ModelProfileToYaml(model.profile())));
  for (const auto& kv : model.named_parameters(true)) {
    torch::Tensor t = kv.value().detach().to(torch::kCPU);
    archive.write("model/" + kv.key(), half ? t.to(torch::kHalf) : t);
  }
  for (const auto& kv : model.named_buffers(true)) {
    torch::Tensor t = kv.value().detach().to(torch::kCPU);
    // Buffers (BatchNorm running statistics) stay float32 even in half checkpoints: a running
    // variance in float16 loses the precision the normalisation divides by.
    archive.write("model/" + kv.key(), t, true);
  }
  if (extra) extra(archive);
  std::ostringstream bytes;
  try {
    archive.save_to(bytes);
  } catch (const c10::Error& e) {
    return IoError(path + ": cannot serialise checkpoint: " + e.what_without_backtrace());
  }
  return WriteFileAtomically(path, bytes.str());
}

Status VerifyArchiveIntegrity(const std::string& path) {
  unzFile z = unzOpen64(path.c_str());
  if (!z) return ParseError(path + ": not a movedepth checkpoint (not a zip archive, or its directory is damaged)");
  std::vector<char> buf(1 << 16);
  Status status = Status::Ok();
  int r = unzGoToFirstFile(z);
  for (; r == UNZ_OK; r = unzGoToNextFile(z)) {
    char name[512] = {0};
    unz_file_info64 info;
    if (unzGetCurrentFileInfo64(z, &info, name, sizeof(name), nullptr, 0, nullptr, 0) != UNZ_OK ||
        unzOpenCurrentFile(z) != UNZ_OK) {
      status = ParseError(path + ": an entry of the archive cannot be read: the file is corrupt");
      break;
    }
    int n = 0;
    while ((n = unzReadCurrentFile(z, buf.data(), static_cast<unsigned>(buf.size()))) > 0) {
    }
    const int closed = unzCloseCurrentFile(z);
    if (n < 0 || closed != UNZ_OK) {
      status = ParseError(path + ": entry '" + name + "' " +
                          (closed == UNZ_CRCERROR ? "fails its CRC check" : "cannot be read") +
                          ": the file is corrupt (copy or export it again)");
      break;
    }
  }
  if (status.ok() && r != UNZ_END_OF_LIST_OF_FILE) status = ParseError(path + ": the archive's directory is damaged");
  unzClose(z);
  return status;
}

Result<MoveDepthModel> LoadCheckpoint(const std::string& path, const std::string& expected_profile,
                                      const ArchiveReader& extra) {
  if (!FileExists(path)) return NotFound(path + ": checkpoint does not exist");
  torch::serialize::InputArchive archive;
  MOVEDEPTH_RETURN_IF_ERROR(VerifyArchiveIntegrity(path));
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    return ParseError(path + ": not a movedepth checkpoint (cannot read the archive)");
  }
  c10::IValue format, version, profile_yaml;
  if (!archive.try_read("format", format) || !format.isString() ||
      format.toStringRef() != "movedepth-checkpoint") {
    return ParseError(path + ": not a movedepth checkpoint (no 'format' record)");
  }
  if (!archive.try_read("version", version) || !version.isInt() || version.toInt() != kCheckpointVersion) {
    return ParseError(path + ": checkpoint format version " +
                      (version.isInt() ? std::to_string(version.toInt()) : std::string("?")) +
                      " is not supported (this build reads version " + std::to_string(kCheckpointVersion) + ")");
  }
  if (!archive.try_read("profile", profile_yaml) || !profile_yaml.isString()) {
    return ParseError(path + ": checkpoint has no model profile");
  }
  MOVEDEPTH_ASSIGN_OR_RETURN(ModelProfile profile, ParseModelProfile(profile_yaml.toStringRef(), path + " (profile)"));
  if (!expected_profile.empty() && profile.name != expected_profile) {
    return InvalidArgument(path + ": model profile is '" + profile.name + "' but '" + expected_profile +
                           "' was asked for");
  }
  MoveDepthModel model(profile);
  torch::NoGradGuard no_grad;
  auto load = [&](const std::string& key, torch::Tensor& dst, bool buffer) -> Status {
    torch::Tensor t;
    if (!archive.try_read("model/" + key, t, buffer)) {
      return ParseError(path + ": weight '" + key + "' is missing");
    }
    if (t.sizes() != dst.sizes()) {
      std::ostringstream s;
      s << path << ": weight '" << key << "' has shape " << t.sizes() << ", the profile expects " << dst.sizes();
      return ParseError(s.str());
    }
    if (!torch::isfinite(t).all().item<bool>()) {
      return ParseError(path + ": weight '" + key + "' has non-finite values (NaN or infinity): the model is unusable");
    }
    dst.copy_(t.to(dst.scalar_type()));
    return Status::Ok();
  };
  for (auto& kv : model->named_parameters(true)) MOVEDEPTH_RETURN_IF_ERROR(load(kv.key(), kv.value(), false));
  for (auto& kv : model->named_buffers(true)) MOVEDEPTH_RETURN_IF_ERROR(load(kv.key(), kv.value(), true));
  if (extra) MOVEDEPTH_RETURN_IF_ERROR(extra(archive));
  return model;
}

}  // namespace movedepth::net
