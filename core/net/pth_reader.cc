#include "pth_reader.h"

#include <caffe2/serialize/inline_container.h>

#include <cstring>
#include <map>
#include <memory>
#include <variant>

namespace movedepth::net {
namespace {

struct Value;
using Ptr = std::shared_ptr<Value>;

struct Global {
  std::string name;  // "module.name"
};
struct Storage {
  std::string key;
  torch::ScalarType dtype;
};
struct Mark {};
struct Dict {
  std::vector<std::pair<Ptr, Ptr>> items;
};

struct Value {
  std::variant<std::monostate, bool, int64_t, double, std::string, std::vector<Ptr>, Dict, Global,
               Storage, torch::Tensor, Mark>
      v;
  bool is_tuple = false;
};

Ptr Make(decltype(Value::v) v, bool tuple = false) {
  auto p = std::make_shared<Value>();
  p->v = std::move(v);
  p->is_tuple = tuple;
  return p;
}

class Unpickler {
 public:
  Unpickler(const uint8_t* data, size_t size, caffe2::serialize::PyTorchStreamReader& zip,
            std::string path)
      : p_(data), end_(data + size), zip_(zip), path_(std::move(path)) {}

  Result<Ptr> Run() {
    while (p_ < end_) {
      const uint8_t op = *p_++;
      Status s = Step(op);
      if (truncated_) return Err("truncated pickle");
      if (!s.ok()) return s;
      if (op == '.') {
        if (stack_.empty()) return Err("empty stack at STOP");
        return stack_.back();
      }
    }
    return Err("no STOP opcode");
  }

 private:
  Status Err(const std::string& what) const { return ParseError(path_ + ": state dict pickle: " + what); }
  bool Need(size_t n) const { return static_cast<size_t>(end_ - p_) >= n; }
  // Bounds-checked: past the end it returns 0 and marks the pickle truncated (Run() reports it).
  template <typename T>
  T ReadLe() {
    T v{};
    if (!Need(sizeof(T))) {
      truncated_ = true;
      p_ = end_;
      return v;
    }
    std::memcpy(&v, p_, sizeof(T));
    p_ += sizeof(T);
    return v;
  }
  std::string ReadLine() {
    const uint8_t* s = p_;
    while (p_ < end_ && *p_ != '\n') ++p_;
    std::string out(reinterpret_cast<const char*>(s), p_ - s);
    if (p_ < end_) ++p_;
    return out;
  }
  Result<std::vector<Ptr>> PopMark() {
    std::vector<Ptr> items;
    while (!stack_.empty()) {
      Ptr top = stack_.back();
      stack_.pop_back();
      if (std::holds_alternative<Mark>(top->v)) {
        std::reverse(items.begin(), items.end());
        return items;
      }
      items.push_back(top);
    }
    return Err("MARK not found");
  }
  Result<Ptr> Pop() {
    if (stack_.empty()) return Err("stack underflow");
    Ptr v = stack_.back();
    stack_.pop_back();
    return v;
  }

  Result<Ptr> Reduce(const Ptr& callable, const Ptr& args) {
    const auto* g = std::get_if<Global>(&callable->v);
    const auto* a = std::get_if<std::vector<Ptr>>(&args->v);
    if (!g || !a) return Err("REDUCE on a non-global");
    if (g->name == "collections.OrderedDict") return Make(Dict{});
    if (g->name == "torch._utils._rebuild_tensor_v2") {
      if (a->size() < 4) return Err("_rebuild_tensor_v2 with too few arguments");
      const auto* st = std::get_if<Storage>(&(*a)[0]->v);
      const auto* off = std::get_if<int64_t>(&(*a)[1]->v);
      const auto* size = std::get_if<std::vector<Ptr>>(&(*a)[2]->v);
      const auto* stride = std::get_if<std::vector<Ptr>>(&(*a)[3]->v);
      if (!st || !off || !size || !stride) return Err("malformed _rebuild_tensor_v2 arguments");
      std::vector<int64_t> sz, sd;
      for (const Ptr& e : *size) sz.push_back(std::get<int64_t>(e->v));
      for (const Ptr& e : *stride) sd.push_back(std::get<int64_t>(e->v));
      if (sz.size() != sd.size() || sz.size() > 16) return Err("_rebuild_tensor_v2 with a malformed shape");
      const std::string record = "data/" + st->key;
      if (!zip_.hasRecord(record)) return Err("missing tensor record " + record);
      auto [data, bytes] = zip_.getRecord(record);
      const size_t elem = c10::elementSize(st->dtype);
      const int64_t numel = static_cast<int64_t>(bytes / elem);
      // The view must lie inside the record: offset + sum((size - 1) * stride) < numel, all
      // non-negative, computed without overflow.
      bool empty = false;
      int64_t last = *off;
      for (size_t i = 0; i < sz.size(); ++i) {
        if (sz[i] < 0 || sd[i] < 0) return Err("_rebuild_tensor_v2 with a negative size or stride");
        empty = empty || sz[i] == 0;
      }
      if (*off < 0) return Err("_rebuild_tensor_v2 with a negative offset");
      for (size_t i = 0; i < sz.size() && !empty; ++i) {
        int64_t reach = 0;
        if (__builtin_mul_overflow(sz[i] - 1, sd[i], &reach) || __builtin_add_overflow(last, reach, &last)) {
          return Err("_rebuild_tensor_v2 shape overflows");
        }
      }
      if (!empty && last >= numel) {
        return Err("tensor " + record + " reaches element " + std::to_string(last) + " of " + std::to_string(numel));
      }
      torch::Tensor flat = torch::empty({numel}, torch::TensorOptions().dtype(st->dtype));
      if (numel > 0) std::memcpy(flat.data_ptr(), data.get(), static_cast<size_t>(numel) * elem);
      return Make(flat.as_strided(sz, sd, empty ? 0 : *off).clone());
    }
    return Err("unsupported callable " + g->name);
  }

  Status Step(uint8_t op) {
    switch (op) {
      case 0x80: if (!Need(1)) return Err("truncated"); ++p_; return Status::Ok();  // PROTO
      case '}': stack_.push_back(Make(Dict{})); return Status::Ok();
      case ']': stack_.push_back(Make(std::vector<Ptr>{})); return Status::Ok();
      case ')': stack_.push_back(Make(std::vector<Ptr>{}, true)); return Status::Ok();
      case '(': stack_.push_back(Make(Mark{})); return Status::Ok();
      case 'N': stack_.push_back(Make(std::monostate{})); return Status::Ok();
      case 0x88: stack_.push_back(Make(true)); return Status::Ok();
      case 0x89: stack_.push_back(Make(false)); return Status::Ok();
      case 'K': if (!Need(1)) return Err("truncated"); stack_.push_back(Make(static_cast<int64_t>(ReadLe<uint8_t>()))); return Status::Ok();
      case 'M': if (!Need(2)) return Err("truncated"); stack_.push_back(Make(static_cast<int64_t>(ReadLe<uint16_t>()))); return Status::Ok();
      case 'J': if (!Need(4)) return Err("truncated"); stack_.push_back(Make(static_cast<int64_t>(ReadLe<int32_t>()))); return Status::Ok();
      case 0x8a: {  // LONG1
        if (!Need(1)) return Err("truncated");
        const int n = ReadLe<uint8_t>();
        if (n > 8 || !Need(n)) return Err("LONG1 too large");
        int64_t v = 0;
        for (int i = 0; i < n; ++i) v |= static_cast<int64_t>(p_[i]) << (8 * i);
        if (n > 0 && n < 8 && (p_[n - 1] & 0x80)) v -= (int64_t{1} << (8 * n));
        p_ += n;
        stack_.push_back(Make(v));
        return Status::Ok();
      }
      case 'G': {  // BINFLOAT, big-endian
        if (!Need(8)) return Err("truncated");
        uint64_t bits = 0;
        for (int i = 0; i < 8; ++i) bits = (bits << 8) | p_[i];
        p_ += 8;
        double d;
        std::memcpy(&d, &bits, 8);
        stack_.push_back(Make(d));
        return Status::Ok();
      }
      case 'X': {
        if (!Need(4)) return Err("truncated");
        const uint32_t n = ReadLe<uint32_t>();
        if (!Need(n)) return Err("truncated string");
        stack_.push_back(Make(std::string(reinterpret_cast<const char*>(p_), n)));
        p_ += n;
        return Status::Ok();
      }
      case 'c': {
        const std::string mod = ReadLine(), name = ReadLine();
        stack_.push_back(Make(Global{mod + "." + name}));
        return Status::Ok();
      }
      case 'q': case 'r': {
        // Found by tests/fuzz (pth): BINPUT on an empty stack read stack_.back() of an empty vector.
        if (stack_.empty()) return Err("memo put with an empty stack");
        const uint32_t k = op == 'q' ? ReadLe<uint8_t>() : ReadLe<uint32_t>();
        memo_[k] = stack_.back();
        return Status::Ok();
      }
      case 'h': case 'j': {
        const uint32_t k = op == 'h' ? ReadLe<uint8_t>() : ReadLe<uint32_t>();
        auto it = memo_.find(k);
        if (it == memo_.end()) return Err("memo key " + std::to_string(k) + " missing");
        stack_.push_back(it->second);
        return Status::Ok();
      }
      case 't': {
        MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<Ptr> items, PopMark());
        stack_.push_back(Make(items, true));
        return Status::Ok();
      }
      case 0x85: case 0x86: case 0x87: {
        const size_t n = op - 0x84;
        if (stack_.size() < n) return Err("stack underflow");
        std::vector<Ptr> items(stack_.end() - n, stack_.end());
        stack_.resize(stack_.size() - n);
        stack_.push_back(Make(items, true));
        return Status::Ok();
      }
      case 'Q': {  // BINPERSID: ('storage', StorageType, key, location, numel)
        MOVEDEPTH_ASSIGN_OR_RETURN(Ptr pid, Pop());
        const auto* t = std::get_if<std::vector<Ptr>>(&pid->v);
        if (!t || t->size() < 3) return Err("malformed persistent id");
        const auto* type = std::get_if<Global>(&(*t)[1]->v);
        const auto* key = std::get_if<std::string>(&(*t)[2]->v);
        if (!type || !key) return Err("malformed storage id");
        static const std::map<std::string, torch::ScalarType> kTypes = {
            {"torch.FloatStorage", torch::kFloat}, {"torch.DoubleStorage", torch::kDouble},
            {"torch.HalfStorage", torch::kHalf},   {"torch.LongStorage", torch::kLong},
            {"torch.IntStorage", torch::kInt},     {"torch.BoolStorage", torch::kBool},
            {"torch.ByteStorage", torch::kByte},   {"torch.BFloat16Storage", torch::kBFloat16}};
        auto it = kTypes.find(type->name);
        if (it == kTypes.end()) return Err("unsupported storage type " + type->name);
        stack_.push_back(Make(Storage{*key, it->second}));
        return Status::Ok();
      }
      case 'R': {
        MOVEDEPTH_ASSIGN_OR_RETURN(Ptr args, Pop());
        MOVEDEPTH_ASSIGN_OR_RETURN(Ptr callable, Pop());
        MOVEDEPTH_ASSIGN_OR_RETURN(Ptr out, Reduce(callable, args));
        stack_.push_back(out);
        return Status::Ok();
      }
      case 'b': {  // BUILD: the state (OrderedDict _metadata) is not needed
        MOVEDEPTH_ASSIGN_OR_RETURN(Ptr state, Pop());
        (void)state;
        return Status::Ok();
      }
      case 's': case 'u': {
        std::vector<Ptr> items;
        if (op == 'u') {
          MOVEDEPTH_ASSIGN_OR_RETURN(items, PopMark());
        } else {
          MOVEDEPTH_ASSIGN_OR_RETURN(Ptr v, Pop());
          MOVEDEPTH_ASSIGN_OR_RETURN(Ptr k, Pop());
          items = {k, v};
        }
        if (stack_.empty()) return Err("SETITEMS without a dict");
        auto* d = std::get_if<Dict>(&stack_.back()->v);
        if (!d || items.size() % 2) return Err("SETITEMS on a non-dict");
        for (size_t i = 0; i < items.size(); i += 2) d->items.push_back({items[i], items[i + 1]});
        return Status::Ok();
      }
      case 'a': case 'e': {
        std::vector<Ptr> items;
        if (op == 'e') {
          MOVEDEPTH_ASSIGN_OR_RETURN(items, PopMark());
        } else {
          MOVEDEPTH_ASSIGN_OR_RETURN(Ptr v, Pop());
          items = {v};
        }
        if (stack_.empty()) return Err("APPENDS without a list");
        auto* l = std::get_if<std::vector<Ptr>>(&stack_.back()->v);
        if (!l) return Err("APPENDS on a non-list");
        l->insert(l->end(), items.begin(), items.end());
        return Status::Ok();
      }
      case '.': return Status::Ok();
      default: {
        char buf[8];
        std::snprintf(buf, sizeof(buf), "0x%02x", op);
        return Err(std::string("unsupported pickle opcode ") + buf);
      }
    }
  }

  const uint8_t* p_;
  const uint8_t* end_;
  caffe2::serialize::PyTorchStreamReader& zip_;
  std::string path_;
  std::vector<Ptr> stack_;
  std::map<uint32_t, Ptr> memo_;
  bool truncated_ = false;
};

}  // namespace

namespace {
Result<NamedTensors> ReadStateDictPthUnguarded(const std::string& path) {
  std::unique_ptr<caffe2::serialize::PyTorchStreamReader> zip;
  try {
    zip = std::make_unique<caffe2::serialize::PyTorchStreamReader>(path);
  } catch (const c10::Error& e) {
    return ParseError(path + ": not a PyTorch zip checkpoint (" + e.what_without_backtrace() + ")");
  }
  if (!zip->hasRecord("data.pkl")) return ParseError(path + ": no data.pkl in the archive");
  auto [data, size] = zip->getRecord("data.pkl");
  Result<Ptr> root = Unpickler(static_cast<const uint8_t*>(data.get()), size, *zip, path).Run();
  if (!root.ok()) return root.status();
  const auto* dict = std::get_if<Dict>(&(*root)->v);
  if (!dict) return ParseError(path + ": top-level object is not a state dict");
  NamedTensors out;
  for (const auto& [k, v] : dict->items) {
    const auto* key = std::get_if<std::string>(&k->v);
    if (!key) return ParseError(path + ": state dict key is not a string");
    // Monodepth2-style encoder files also store plain numbers (height, width, use_stereo).
    if (const auto* t = std::get_if<torch::Tensor>(&v->v)) out.emplace_back(*key, *t);
  }
  return out;
}
}  // namespace

Result<NamedTensors> ReadStateDictPth(const std::string& path) {
  // The zip reader throws on corrupt records (a bad offset, CRC or size) at any getRecord.
  try {
    return ReadStateDictPthUnguarded(path);
  } catch (const c10::Error& e) {
    return ParseError(path + ": corrupt PyTorch archive (" + e.what_without_backtrace() + ")");
  } catch (const std::exception& e) {
    return ParseError(path + ": corrupt PyTorch archive (" + e.what() + ")");
  }
}

}  // namespace movedepth::net
