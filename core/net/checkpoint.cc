#include "checkpoint.h"

#include <minizip/unzip.h>

#include <algorithm>
#include <cstring>
#include <sstream>
#include <string_view>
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

namespace {

// minizip reads through these callbacks from a buffer in memory: the file is read once, and the
// bytes checked are the bytes loaded (minizip's stdio functions seek and read a few bytes at a
// time, ~11 ms for a small checkpoint).
struct MemoryStream {
  const std::string_view* bytes;
  uint64_t pos = 0;
};

voidpf MemOpen(voidpf opaque, const void*, int mode) {
  if ((mode & ZLIB_FILEFUNC_MODE_READWRITEFILTER) != ZLIB_FILEFUNC_MODE_READ) return nullptr;
  return new MemoryStream{static_cast<const std::string_view*>(opaque)};
}
uLong MemRead(voidpf, voidpf stream, void* buf, uLong size) {
  auto* m = static_cast<MemoryStream*>(stream);
  const uint64_t left = m->pos < m->bytes->size() ? m->bytes->size() - m->pos : 0;
  const uLong n = static_cast<uLong>(std::min<uint64_t>(size, left));
  std::memcpy(buf, m->bytes->data() + m->pos, n);
  m->pos += n;
  return n;
}
uLong MemWrite(voidpf, voidpf, const void*, uLong) { return 0; }
ZPOS64_T MemTell(voidpf, voidpf stream) { return static_cast<MemoryStream*>(stream)->pos; }
long MemSeek(voidpf, voidpf stream, ZPOS64_T offset, int origin) {
  auto* m = static_cast<MemoryStream*>(stream);
  const uint64_t size = m->bytes->size();
  uint64_t base = 0;
  switch (origin) {
    case ZLIB_FILEFUNC_SEEK_SET: base = 0; break;
    case ZLIB_FILEFUNC_SEEK_CUR: base = m->pos; break;
    case ZLIB_FILEFUNC_SEEK_END: base = size; break;
    default: return -1;
  }
  // minizip passes backward offsets from the end as unsigned wrap-arounds; past either end fails.
  const uint64_t to = base + offset;
  if (to > size) return -1;
  m->pos = to;
  return 0;
}
int MemClose(voidpf, voidpf stream) {
  delete static_cast<MemoryStream*>(stream);
  return 0;
}
int MemError(voidpf, voidpf) { return 0; }

}  // namespace

Status VerifyArchiveBytes(std::string_view bytes, const std::string& name) {
  zlib_filefunc64_def io{MemOpen, MemRead, MemWrite, MemTell, MemSeek, MemClose, MemError, &bytes};
  unzFile z = unzOpen2_64(name.c_str(), &io);
  if (!z) return ParseError(name + ": not a movedepth checkpoint (not a zip archive, or its directory is damaged)");
  std::vector<char> buf(1 << 16);
  Status status = Status::Ok();
  int r = unzGoToFirstFile(z);
  for (; r == UNZ_OK; r = unzGoToNextFile(z)) {
    char entry[512] = {0};
    unz_file_info64 info;
    if (unzGetCurrentFileInfo64(z, &info, entry, sizeof(entry), nullptr, 0, nullptr, 0) != UNZ_OK ||
        unzOpenCurrentFile(z) != UNZ_OK) {
      status = ParseError(name + ": an entry of the archive cannot be read: the file is corrupt");
      break;
    }
    int n = 0;
    while ((n = unzReadCurrentFile(z, buf.data(), static_cast<unsigned>(buf.size()))) > 0) {
    }
    const int closed = unzCloseCurrentFile(z);
    if (n < 0 || closed != UNZ_OK) {
      status = ParseError(name + ": entry '" + entry + "' " +
                          (closed == UNZ_CRCERROR ? "fails its CRC check" : "cannot be read") +
                          ": the file is corrupt (copy or export it again)");
      break;
    }
  }
  if (status.ok() && r != UNZ_END_OF_LIST_OF_FILE) status = ParseError(name + ": the archive's directory is damaged");
  unzClose(z);
  return status;
}

Result<MoveDepthModel> LoadCheckpoint(const std::string& path, const std::string& expected_profile,
                                      const ArchiveReader& extra) {
  if (!FileExists(path)) return NotFound(path + ": checkpoint does not exist");
  MOVEDEPTH_ASSIGN_OR_RETURN(const std::string bytes, ReadFileBytes(path));
  return LoadCheckpointBytes(bytes, path, expected_profile, extra);
}

namespace {

Result<MoveDepthModel> LoadCheckpointBytesUnguarded(std::string_view bytes, const std::string& path,
                                                    const std::string& expected_profile, const ArchiveReader& extra) {
  MOVEDEPTH_RETURN_IF_ERROR(VerifyArchiveBytes(bytes, path));
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(bytes.data(), bytes.size());
  } catch (const std::exception& e) {
    // c10::Error, and torch::jit::ErrorReport (not a c10::Error: found by tests/fuzz, a record
    // naming a type the archive does not define) escaped as an uncaught exception.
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

}  // namespace

Result<MoveDepthModel> LoadCheckpointBytes(std::string_view bytes, const std::string& path,
                                           const std::string& expected_profile, const ArchiveReader& extra) {
  // LibTorch reports a malformed archive by throwing, not always c10::Error; nothing escapes.
  return GuardExceptions(path, [&] { return LoadCheckpointBytesUnguarded(bytes, path, expected_profile, extra); });
}

}  // namespace movedepth::net
