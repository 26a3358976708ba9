#include "cloud_readers.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include <pcl/io/lzf.h>

namespace movedepth::internal {
namespace {

constexpr size_t kMaxHeaderBytes = 1 << 20;

// A scalar type: bytes, and how to decode it.
enum class Scalar { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseScalar(const std::string& name, Scalar* s) {
  static const std::map<std::string, Scalar> kTypes = {
      {"char", Scalar::kInt8},     {"int8", Scalar::kInt8},       {"uchar", Scalar::kUint8},
      {"uint8", Scalar::kUint8},   {"short", Scalar::kInt16},     {"int16", Scalar::kInt16},
      {"ushort", Scalar::kUint16}, {"uint16", Scalar::kUint16},   {"int", Scalar::kInt32},
      {"int32", Scalar::kInt32},   {"uint", Scalar::kUint32},     {"uint32", Scalar::kUint32},
      {"float", Scalar::kFloat32}, {"float32", Scalar::kFloat32}, {"double", Scalar::kFloat64},
      {"float64", Scalar::kFloat64}};
  const auto it = kTypes.find(name);
  if (it == kTypes.end()) return false;
  *s = it->second;
  return true;
}

size_t Bytes(Scalar s) {
  switch (s) {
    case Scalar::kInt8: case Scalar::kUint8: return 1;
    case Scalar::kInt16: case Scalar::kUint16: return 2;
    case Scalar::kInt32: case Scalar::kUint32: case Scalar::kFloat32: return 4;
    case Scalar::kFloat64: return 8;
  }
  return 0;
}

bool IsFloat(Scalar s) { return s == Scalar::kFloat32 || s == Scalar::kFloat64; }

struct Property {
  std::string name;
  Scalar type = Scalar::kFloat32;
  bool list = false;
  Scalar count_type = Scalar::kUint8;
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> props;
  bool FixedSize() const {
    return std::none_of(props.begin(), props.end(), [](const Property& p) { return p.list; });
  }
  size_t RowBytes() const {
    size_t n = 0;
    for (const Property& p : props) n += Bytes(p.type);
    return n;
  }
};

enum class Format { kAscii, kLittle, kBig };

// Reads values of one PLY body, binary or ASCII, from a stream; errors say where.
class BodyReader {
 public:
  BodyReader(std::istream& in, Format f, std::string path) : in_(in), format_(f), path_(std::move(path)) {}

  Status Read(Scalar s, double* v, const std::string& where) {
    if (format_ == Format::kAscii) {
      std::string tok;
      if (!(in_ >> tok)) return ParseError(path_ + ": " + where + ": data ends early (truncated file)");
      char* end = nullptr;
      *v = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0') {
        return ParseError(path_ + ": " + where + ": '" + tok.substr(0, 32) + "' is not a number");
      }
      if (!IsFloat(s) && (*v != std::floor(*v))) {
        return ParseError(path_ + ": " + where + ": '" + tok.substr(0, 32) + "' is not an integer");
      }
      return Status::Ok();
    }
    unsigned char b[8];
    const size_t n = Bytes(s);
    if (!in_.read(reinterpret_cast<char*>(b), static_cast<std::streamsize>(n))) {
      return ParseError(path_ + ": " + where + ": data ends early (truncated file)");
    }
    const bool little_host = [] {
      const uint16_t one = 1;
      unsigned char c;
      std::memcpy(&c, &one, 1);
      return c == 1;
    }();
    if ((format_ == Format::kLittle) != little_host) std::reverse(b, b + n);
    switch (s) {
      case Scalar::kInt8: *v = static_cast<int8_t>(b[0]); break;
      case Scalar::kUint8: *v = b[0]; break;
      case Scalar::kInt16: { int16_t x; std::memcpy(&x, b, 2); *v = x; break; }
      case Scalar::kUint16: { uint16_t x; std::memcpy(&x, b, 2); *v = x; break; }
      case Scalar::kInt32: { int32_t x; std::memcpy(&x, b, 4); *v = x; break; }
      case Scalar::kUint32: { uint32_t x; std::memcpy(&x, b, 4); *v = x; break; }
      case Scalar::kFloat32: { float x; std::memcpy(&x, b, 4); *v = x; break; }
      case Scalar::kFloat64: std::memcpy(v, b, 8); break;
    }
    return Status::Ok();
  }

 private:
  std::istream& in_;
  Format format_;
  std::string path_;
};

bool Printable(const std::string& line) {
  return std::all_of(line.begin(), line.end(), [](char c) {
    const unsigned char u = static_cast<unsigned char>(c);
    return u == '\t' || (u >= 0x20 && u < 0x7f);
  });
}

// A non-negative integer count token, at most 1e12.
bool ParseCount(const std::string& tok, uint64_t* out) {
  if (tok.empty() || tok.size() > 13) return false;
  if (!std::all_of(tok.begin(), tok.end(), [](char c) { return c >= '0' && c <= '9'; })) return false;
  const uint64_t v = std::strtoull(tok.c_str(), nullptr, 10);
  if (v > 1000000000000ULL) return false;
  *out = v;
  return true;
}

uint8_t Colour(double v, bool unit) {
  if (unit) v *= 255.0;
  if (!(v > 0)) return 0;
  return static_cast<uint8_t>(std::min(255.0, std::round(v)));
}

}  // namespace

Result<std::vector<MapPoint>> ReadPlyPoints(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFound(path + ": cannot open PLY file");
  in.seekg(0, std::ios::end);
  const long long file_size = static_cast<long long>(in.tellg());
  in.seekg(0);

  Format format = Format::kAscii;
  bool have_format = false, ended = false;
  std::vector<Element> elements;
  size_t header_bytes = 0;
  int line_no = 0;
  for (std::string line; !ended && std::getline(in, line);) {
    ++line_no;
    header_bytes += line.size() + 1;
    const std::string at = path + ":" + std::to_string(line_no) + ": ";
    if (header_bytes > kMaxHeaderBytes) return ParseError(at + "PLY header longer than 1 MB (no end_header?)");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line_no == 1) {
      if (line != "ply") return ParseError(path + ":1: not a PLY file (no 'ply' magic line)");
      continue;
    }
    if (!Printable(line)) return ParseError(at + "PLY header line has non-printable characters");
    std::istringstream ls(line);
    std::vector<std::string> w;
    for (std::string t; ls >> t;) w.push_back(t);
    if (w.empty()) continue;
    if (w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "format") {
      if (w.size() != 3 || w[2] != "1.0") return ParseError(at + "expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
      if (w[1] == "ascii") format = Format::kAscii;
      else if (w[1] == "binary_little_endian") format = Format::kLittle;
      else if (w[1] == "binary_big_endian") format = Format::kBig;
      else return ParseError(at + "unknown PLY format '" + w[1] + "'");
      have_format = true;
    } else if (w[0] == "element") {
      Element e;
      if (w.size() != 3) return ParseError(at + "expected 'element <name> <count>'");
      e.name = w[1];
      if (!ParseCount(w[2], &e.count)) return ParseError(at + "element '" + w[1] + "' has an invalid count '" + w[2] + "'");
      for (const Element& o : elements)
        if (o.name == e.name) return ParseError(at + "element '" + e.name + "' declared twice");
      elements.push_back(e);
    } else if (w[0] == "property") {
      if (elements.empty()) return ParseError(at + "property before any element");
      Property p;
      if (w.size() == 3) {
        if (!ParseScalar(w[1], &p.type)) return ParseError(at + "unknown property type '" + w[1] + "'");
        p.name = w[2];
      } else if (w.size() == 5 && w[1] == "list") {
        if (!ParseScalar(w[2], &p.count_type) || IsFloat(p.count_type)) return ParseError(at + "invalid list count type '" + w[2] + "'");
        if (!ParseScalar(w[3], &p.type)) return ParseError(at + "unknown property type '" + w[3] + "'");
        p.list = true;
        p.name = w[4];
      } else {
        return ParseError(at + "expected 'property <type> <name>' or 'property list <count type> <type> <name>'");
      }
      for (const Property& o : elements.back().props)
        if (o.name == p.name) return ParseError(at + "property '" + p.name + "' declared twice");
      elements.back().props.push_back(p);
    } else if (w[0] == "end_header") {
      ended = true;
    } else {
      return ParseError(at + "unexpected PLY header line '" + line.substr(0, 40) + "'");
    }
  }
  if (!ended) return ParseError(path + ": PLY header has no end_header line");
  if (!have_format) return ParseError(path + ": PLY header has no format line");
  const auto vit = std::find_if(elements.begin(), elements.end(), [](const Element& e) { return e.name == "vertex"; });
  if (vit == elements.end()) return ParseError(path + ": PLY file has no 'vertex' element");
  int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1, ic = -1;
  for (size_t i = 0; i < vit->props.size(); ++i) {
    const Property& p = vit->props[i];
    if (p.list) return ParseError(path + ": vertex property '" + p.name + "' is a list (point clouds only)");
    const int k = static_cast<int>(i);
    if (p.name == "x") ix = k;
    if (p.name == "y") iy = k;
    if (p.name == "z") iz = k;
    if (p.name == "red" || p.name == "diffuse_red") ir = k;
    if (p.name == "green" || p.name == "diffuse_green") ig = k;
    if (p.name == "blue" || p.name == "diffuse_blue") ib = k;
    if (p.name == "confidence") ic = k;
  }
  if (ix < 0 || iy < 0 || iz < 0) return ParseError(path + ": PLY vertices have no x, y, z properties");

  // Before allocating: the fixed-size elements must fit in what follows the header.
  const long long body = file_size - static_cast<long long>(in.tellg());
  long double need = 0;
  for (const Element& e : elements) {
    if (!e.FixedSize()) continue;
    need += static_cast<long double>(e.count) * e.RowBytes() / (format == Format::kAscii ? 2 : 1);
  }
  if (need > body) {
    return ParseError(path + ": the header declares " + std::to_string(static_cast<long long>(need)) + " bytes of " +
                      (format == Format::kAscii ? "ascii" : "binary") + " data but only " + std::to_string(body) +
                      " follow it (truncated file or a corrupt element count)");
  }

  BodyReader reader(in, format, path);
  std::vector<MapPoint> points;
  points.reserve(static_cast<size_t>(vit->count));
  std::vector<double> row;
  for (const Element& e : elements) {
    const bool vertex = &e == &*vit;
    for (uint64_t r = 0; r < e.count; ++r) {
      row.assign(e.props.size(), 0.0);
      for (size_t i = 0; i < e.props.size(); ++i) {
        const Property& p = e.props[i];
        const std::string where = "element '" + e.name + "' row " + std::to_string(r);
        if (!p.list) {
          MOVEDEPTH_RETURN_IF_ERROR(reader.Read(p.type, &row[i], where));
          continue;
        }
        double n = 0;
        MOVEDEPTH_RETURN_IF_ERROR(reader.Read(p.count_type, &n, where));
        if (n < 0 || n > 1e6) return ParseError(path + ": " + where + ": list length " + std::to_string(n) + " out of range");
        for (int k = 0; k < static_cast<int>(n); ++k) {
          double item;
          MOVEDEPTH_RETURN_IF_ERROR(reader.Read(p.type, &item, where));
        }
      }
      if (!vertex) continue;
      MapPoint m;
      m.position = Eigen::Vector3f(static_cast<float>(row[ix]), static_cast<float>(row[iy]), static_cast<float>(row[iz]));
      if (!m.position.allFinite()) continue;
      if (ir >= 0) m.r = Colour(row[ir], IsFloat(e.props[ir].type));
      if (ig >= 0) m.g = Colour(row[ig], IsFloat(e.props[ig].type));
      if (ib >= 0) m.b = Colour(row[ib], IsFloat(e.props[ib].type));
      if (ic >= 0) m.confidence = static_cast<float>(row[ic]);
      points.push_back(m);
    }
  }
  return points;
}

namespace {

struct PcdField {
  std::string name;
  char type = 'F';
  uint64_t size = 4, count = 1;
};
struct PcdHeader {
  std::vector<PcdField> fields;
  uint64_t points = 0, row = 0;
  std::string data;
  long long data_offset = 0, file_size = 0;
};

Result<PcdHeader> ParsePcdHeader(std::ifstream& in, const std::string& path) {
  in.seekg(0, std::ios::end);
  PcdHeader h;
  h.file_size = static_cast<long long>(in.tellg());
  in.seekg(0);
  std::map<std::string, std::vector<std::string>> keys;
  int line_no = 0;
  size_t header_bytes = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    header_bytes += line.size() + 1;
    const std::string at = path + ":" + std::to_string(line_no) + ": ";
    if (header_bytes > kMaxHeaderBytes) return ParseError(at + "PCD header longer than 1 MB (no DATA line?)");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!Printable(line)) return ParseError(at + "PCD header line has non-printable characters");
    std::istringstream ls(line);
    std::vector<std::string> w;
    for (std::string t; ls >> t;) w.push_back(t);
    if (w.empty() || w[0][0] == '#') continue;
    static const char* kKeys[] = {"VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA"};
    if (std::find(std::begin(kKeys), std::end(kKeys), w[0]) == std::end(kKeys)) {
      return ParseError(at + "unexpected PCD header line '" + line.substr(0, 40) + "'");
    }
    if (keys.count(w[0])) return ParseError(at + "PCD key " + w[0] + " given twice");
    keys[w[0]] = std::vector<std::string>(w.begin() + 1, w.end());
    if (w[0] == "DATA") {
      if (w.size() != 2 || (w[1] != "ascii" && w[1] != "binary" && w[1] != "binary_compressed")) {
        return ParseError(at + "expected 'DATA ascii|binary|binary_compressed'");
      }
      h.data = w[1];
      break;
    }
  }
  if (h.data.empty()) return ParseError(path + ": not a PCD file (no DATA line)");
  h.data_offset = static_cast<long long>(in.tellg());
  if (h.data_offset < 0) h.data_offset = h.file_size;
  for (const char* k : {"FIELDS", "SIZE", "TYPE", "WIDTH", "HEIGHT", "POINTS"}) {
    if (!keys.count(k) || keys[k].empty()) return ParseError(path + ": PCD header has no " + k + " line");
  }
  const size_t nf = keys["FIELDS"].size();
  if (keys["SIZE"].size() != nf || keys["TYPE"].size() != nf || (keys.count("COUNT") && keys["COUNT"].size() != nf)) {
    return ParseError(path + ": PCD header: FIELDS, SIZE, TYPE and COUNT have different lengths");
  }
  uint64_t values = 0;
  for (size_t i = 0; i < nf; ++i) {
    PcdField f;
    f.name = keys["FIELDS"][i];
    const std::string& t = keys["TYPE"][i];
    if (!ParseCount(keys["SIZE"][i], &f.size) || (f.size != 1 && f.size != 2 && f.size != 4 && f.size != 8) ||
        (t != "F" && t != "I" && t != "U") || (t == "F" && f.size != 4 && f.size != 8)) {
      return ParseError(path + ": PCD field '" + f.name + "' has an invalid SIZE/TYPE " + keys["SIZE"][i] + "/" + t);
    }
    f.type = t[0];
    if (keys.count("COUNT") && (!ParseCount(keys["COUNT"][i], &f.count) || f.count < 1 || f.count > 1000000)) {
      return ParseError(path + ": PCD field '" + f.name + "' has an invalid COUNT '" + keys["COUNT"][i] + "'");
    }
    h.row += f.size * f.count;
    values += f.count;
    h.fields.push_back(f);
  }
  uint64_t width = 0, height = 0;
  if (keys["WIDTH"].size() != 1 || !ParseCount(keys["WIDTH"][0], &width) || keys["HEIGHT"].size() != 1 ||
      !ParseCount(keys["HEIGHT"][0], &height) || keys["POINTS"].size() != 1 || !ParseCount(keys["POINTS"][0], &h.points)) {
    return ParseError(path + ": PCD WIDTH, HEIGHT and POINTS must be one non-negative integer each");
  }
  if (static_cast<long double>(width) * height != h.points) {
    return ParseError(path + ": PCD WIDTH x HEIGHT (" + std::to_string(width) + " x " + std::to_string(height) +
                      ") is not POINTS (" + std::to_string(h.points) + ")");
  }
  const long long body = h.file_size - h.data_offset;
  long double need = static_cast<long double>(h.points) * h.row;
  if (h.data == "ascii") need = static_cast<long double>(h.points) * values * 2;  // a character and a separator a value
  if (h.data == "binary_compressed") need = h.points > 0 ? 8 : 0;                 // compressed and raw sizes
  if (need > body) {
    return ParseError(path + ": the header declares " + std::to_string(h.points) + " points (" +
                      std::to_string(static_cast<long long>(need)) + " bytes of " + h.data + " data) but only " +
                      std::to_string(body) + " follow it (truncated file or a corrupt POINTS count)");
  }
  return h;
}

double DecodePcd(const unsigned char* p, const PcdField& f) {
  switch (f.type) {
    case 'F':
      if (f.size == 4) { float x; std::memcpy(&x, p, 4); return x; }
      { double x; std::memcpy(&x, p, 8); return x; }
    case 'I':
      switch (f.size) {
        case 1: return static_cast<int8_t>(p[0]);
        case 2: { int16_t x; std::memcpy(&x, p, 2); return x; }
        case 4: { int32_t x; std::memcpy(&x, p, 4); return x; }
        default: { int64_t x; std::memcpy(&x, p, 8); return static_cast<double>(x); }
      }
    default:
      switch (f.size) {
        case 1: return p[0];
        case 2: { uint16_t x; std::memcpy(&x, p, 2); return x; }
        case 4: { uint32_t x; std::memcpy(&x, p, 4); return x; }
        default: { uint64_t x; std::memcpy(&x, p, 8); return static_cast<double>(x); }
      }
  }
}

// PCL packs colour as the bits of a float (or a uint32) 0x00RRGGBB / 0xAARRGGBB.
void UnpackRgb(const unsigned char* p, const PcdField& f, MapPoint* m) {
  if (f.size != 4) return;
  uint32_t v;
  std::memcpy(&v, p, 4);
  m->r = static_cast<uint8_t>((v >> 16) & 0xFF);
  m->g = static_cast<uint8_t>((v >> 8) & 0xFF);
  m->b = static_cast<uint8_t>(v & 0xFF);
}

}  // namespace

Result<std::vector<MapPoint>> ReadPcdPoints(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFound(path + ": cannot open PCD file");
  MOVEDEPTH_ASSIGN_OR_RETURN(PcdHeader h, ParsePcdHeader(in, path));
  int ix = -1, iy = -1, iz = -1, irgb = -1, ic = -1;
  std::vector<uint64_t> offset;  // of each field's first value within a row
  uint64_t at = 0;
  for (size_t i = 0; i < h.fields.size(); ++i) {
    const std::string& n = h.fields[i].name;
    const int k = static_cast<int>(i);
    if (n == "x") ix = k;
    if (n == "y") iy = k;
    if (n == "z") iz = k;
    if (n == "rgb" || n == "rgba") irgb = k;
    if (n == "confidence") ic = k;
    offset.push_back(at);
    at += h.fields[i].size * h.fields[i].count;
  }
  if (ix < 0 || iy < 0 || iz < 0) return ParseError(path + ": PCD fields have no x, y, z");
  const size_t n = static_cast<size_t>(h.points);
  std::vector<unsigned char> rows;  // binary rows, point-major
  if (h.data == "binary") {
    rows.resize(n * h.row);
    in.clear();
    in.seekg(h.data_offset);
    if (!in.read(reinterpret_cast<char*>(rows.data()), static_cast<std::streamsize>(rows.size()))) {
      return ParseError(path + ": PCD binary data ends early (truncated file)");
    }
  } else if (h.data == "binary_compressed") {
    uint32_t sizes[2] = {0, 0};
    in.clear();
    in.seekg(h.data_offset);
    if (!in.read(reinterpret_cast<char*>(sizes), 8)) return ParseError(path + ": PCD compressed data ends early");
    const long long left = h.file_size - h.data_offset - 8;
    if (sizes[0] > left) return ParseError(path + ": PCD compressed size " + std::to_string(sizes[0]) + " exceeds the file (truncated?)");
    if (static_cast<uint64_t>(sizes[1]) != n * h.row) {
      return ParseError(path + ": PCD uncompressed size " + std::to_string(sizes[1]) + " is not POINTS x row bytes (" +
                        std::to_string(n * h.row) + ")");
    }
    std::vector<char> packed(sizes[0]);
    if (!in.read(packed.data(), static_cast<std::streamsize>(packed.size()))) return ParseError(path + ": PCD compressed data ends early");
    std::vector<unsigned char> soa(sizes[1]);
    if (sizes[1] > 0 &&
        pcl::lzfDecompress(packed.data(), sizes[0], soa.data(), sizes[1]) != sizes[1]) {
      return ParseError(path + ": PCD compressed data is corrupt (LZF)");
    }
    // Field-major (all x, then all y, ...) to point-major rows.
    rows.resize(soa.size());
    for (size_t f = 0; f < h.fields.size(); ++f) {
      const uint64_t w = h.fields[f].size * h.fields[f].count;
      for (size_t i = 0; i < n; ++i) std::memcpy(&rows[i * h.row + offset[f]], &soa[n * offset[f] + i * w], w);
    }
  }
  std::vector<MapPoint> points;
  points.reserve(n);
  std::vector<unsigned char> one(h.row);
  for (size_t i = 0; i < n; ++i) {
    const unsigned char* row = nullptr;
    if (h.data == "ascii") {
      for (size_t f = 0; f < h.fields.size(); ++f) {
        for (uint64_t c = 0; c < h.fields[f].count; ++c) {
          std::string tok;
          if (!(in >> tok)) return ParseError(path + ": PCD point " + std::to_string(i) + ": data ends early (truncated file)");
          char* end = nullptr;
          const double v = std::strtod(tok.c_str(), &end);
          if (end == tok.c_str() || *end != '\0') {
            return ParseError(path + ": PCD point " + std::to_string(i) + ": '" + tok.substr(0, 32) + "' is not a number");
          }
          unsigned char* dst = &one[offset[f] + c * h.fields[f].size];
          // Store as the field's own type so that the binary decoding below applies.
          const PcdField& fd = h.fields[f];
          if (fd.type == 'F' && fd.size == 4) { const float x = static_cast<float>(v); std::memcpy(dst, &x, 4); }
          else if (fd.type == 'F') std::memcpy(dst, &v, 8);
          else {
            const double clamped = std::max(-9.2e18, std::min(9.2e18, std::isfinite(v) ? v : 0.0));
            const int64_t x = static_cast<int64_t>(clamped);
            std::memcpy(dst, &x, fd.size);  // little-endian: the low bytes
          }
        }
      }
      row = one.data();
    } else {
      row = &rows[i * h.row];
    }
    MapPoint m;
    m.position = Eigen::Vector3f(static_cast<float>(DecodePcd(row + offset[ix], h.fields[ix])),
                                 static_cast<float>(DecodePcd(row + offset[iy], h.fields[iy])),
                                 static_cast<float>(DecodePcd(row + offset[iz], h.fields[iz])));
    if (!m.position.allFinite()) continue;
    if (irgb >= 0) UnpackRgb(row + offset[irgb], h.fields[irgb], &m);
    if (ic >= 0) m.confidence = static_cast<float>(DecodePcd(row + offset[ic], h.fields[ic]));
    points.push_back(m);
  }
  return points;
}

}  // namespace movedepth::internal
