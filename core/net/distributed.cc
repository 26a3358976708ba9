#include "distributed.h"

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <sstream>
#include <thread>

#ifdef USE_C10D_GLOO
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#endif

namespace movedepth::net {

struct Distributed::Impl {
#ifdef USE_C10D_GLOO
  c10::intrusive_ptr<c10d::TCPStore> store, heartbeat_store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
#endif
  std::string host;
  int port = 0;
  std::chrono::milliseconds timeout{0};
  std::atomic<bool> stop{false};
  std::thread heartbeat;
};

Distributed::~Distributed() {
  if (impl_ && impl_->heartbeat.joinable()) {
    impl_->stop = true;
    impl_->heartbeat.join();
  }
}

namespace {

Distributed* g_sync_bn_group = nullptr;

Result<std::pair<std::string, int>> ParseMaster(const std::string& master) {
  const size_t colon = master.rfind(':');
  if (colon == std::string::npos || colon == 0) {
    return InvalidArgument("--master '" + master + "': expected ADDR:PORT (e.g. 127.0.0.1:29500)");
  }
  char* end = nullptr;
  const long port = std::strtol(master.c_str() + colon + 1, &end, 10);
  if (*end != '\0' || port < 1 || port > 65535) {
    return InvalidArgument("--master '" + master + "': port must be 1..65535");
  }
  return std::make_pair(master.substr(0, colon), static_cast<int>(port));
}

#ifdef USE_C10D_GLOO
// The summed tensor in forward, the summed gradient in backward.
struct AllReduceSum : public torch::autograd::Function<AllReduceSum> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x, c10d::ProcessGroup* pg) {
    ctx->saved_data["pg"] = reinterpret_cast<int64_t>(pg);
    std::vector<torch::Tensor> t = {x.detach().clone().contiguous()};
    if (pg) pg->allreduce(t)->wait();
    return t[0];
  }
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::tensor_list g) {
    auto* pg = reinterpret_cast<c10d::ProcessGroup*>(ctx->saved_data["pg"].toInt());
    std::vector<torch::Tensor> t = {g[0].contiguous().clone()};
    if (pg) pg->allreduce(t)->wait();
    return {t[0], torch::Tensor()};
  }
};
#endif

}  // namespace

void SetSyncBatchNormGroup(Distributed* group) { g_sync_bn_group = group; }
Distributed* SyncBatchNormGroup() { return g_sync_bn_group; }

torch::Tensor SyncBatchNormForward(SyncBatchNormImpl& bn, const torch::Tensor& x) {
  Distributed* group = g_sync_bn_group;
  const int64_t c = x.size(1);
  std::vector<int64_t> dims = {0};
  for (int64_t d = 2; d < x.dim(); ++d) dims.push_back(d);
  std::vector<int64_t> shape(x.dim(), 1);
  shape[1] = c;
  // Statistics in double over every rank's batch: sum, sum of squares, count.
  const torch::Tensor xd = x.to(torch::kDouble);
  const torch::Tensor local = torch::cat({xd.sum(dims), (xd * xd).sum(dims),
                                          torch::full({1}, static_cast<double>(x.numel() / c), xd.options())});
  const torch::Tensor g = group->AllReduceSumAutograd(local);
  const torch::Tensor n = g.slice(0, 2 * c, 2 * c + 1).detach();
  const torch::Tensor mean = g.slice(0, 0, c) / n;
  const torch::Tensor var = g.slice(0, c, 2 * c) / n - mean * mean;
  torch::Tensor y = ((xd - mean.view(shape)) * torch::rsqrt(var + bn.eps).view(shape)).to(x.scalar_type());
  y = y * bn.weight.view(shape) + bn.bias.view(shape);
  {
    torch::NoGradGuard no_grad;
    bn.num_batches_tracked += 1;
    const double count = n.item<double>();
    const double m = bn.momentum;
    bn.running_mean.mul_(1 - m).add_(mean.detach().to(bn.running_mean.scalar_type()) * m);
    bn.running_var.mul_(1 - m).add_((var.detach() * (count / std::max(1.0, count - 1))).to(bn.running_var.scalar_type()) * m);
  }
  return y;
}

Result<std::unique_ptr<Distributed>> Distributed::Connect(const DistributedOptions& o) {
  if (o.world_size < 1 || o.world_size > 4096) return InvalidArgument("--world-size must be 1..4096, got " + std::to_string(o.world_size));
  if (o.rank < 0 || o.rank >= o.world_size) {
    return InvalidArgument("--rank must be 0.." + std::to_string(o.world_size - 1) + ", got " + std::to_string(o.rank));
  }
  if (!(o.timeout_s > 0)) return InvalidArgument("--dist-timeout must be > 0 s");
  if (o.backend != "auto" && o.backend != "gloo" && o.backend != "nccl") {
    return InvalidArgument("--backend '" + o.backend + "': expected auto, gloo or nccl");
  }
  if (o.backend == "nccl") {
    return Unimplemented("--backend nccl: this LibTorch has no CUDA/NCCL (Debian's is CPU-only); use gloo or a CUDA LibTorch");
  }
  auto d = std::unique_ptr<Distributed>(new Distributed());
  d->impl_ = std::make_unique<Impl>();
  d->rank_ = o.rank;
  d->world_ = o.world_size;
  if (o.world_size == 1) return d;
#ifndef USE_C10D_GLOO
  return Unimplemented("this build has no Gloo (install libgloo-dev and rebuild) for --world-size > 1");
#else
  MOVEDEPTH_ASSIGN_OR_RETURN(auto hp, ParseMaster(o.master));
  Impl& m = *d->impl_;
  m.host = hp.first;
  m.port = hp.second;
  m.timeout = std::chrono::milliseconds(static_cast<int64_t>(o.timeout_s * 1000));
  const std::string where = m.host + ":" + std::to_string(m.port);
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(m.port);
    so.isServer = o.rank == 0;
    so.numWorkers = o.world_size;
    so.waitWorkers = true;
    so.timeout = m.timeout;
    m.store = c10::make_intrusive<c10d::TCPStore>(m.host, so);
  } catch (const c10::Error& e) {
    return Unavailable("distributed training: rank " + std::to_string(o.rank) + " at " + where +
                       ": the store did not start or answer within " + std::to_string(static_cast<int>(o.timeout_s)) +
                       " s (" + e.what_without_backtrace() + ")");
  } catch (const std::exception& e) {
    if (o.rank == 0) {
      return Unavailable("distributed training: rank 0 at " + where + ": not every rank joined within " +
                              std::to_string(static_cast<int>(o.timeout_s)) + " s (" + e.what() + ")");
    }
    return Unavailable("distributed training: rank " + std::to_string(o.rank) + " could not reach rank 0's store at " +
                            where + " within " + std::to_string(static_cast<int>(o.timeout_s)) + " s (" + e.what() + ")");
  }
  try {
    auto opts = c10d::ProcessGroupGloo::Options::create(m.timeout);
    const char* ifname = std::getenv("GLOO_SOCKET_IFNAME");
    if (ifname && *ifname) {
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    } else if (m.host == "127.0.0.1" || m.host == "localhost") {
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    } else {
      opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    }
    m.pg = c10::make_intrusive<c10d::ProcessGroupGloo>(m.store, o.rank, o.world_size, opts);
    // A second connection for the heartbeats (the main one may be blocked in a wait).
    c10d::TCPStoreOptions ho;
    ho.port = static_cast<uint16_t>(m.port);
    ho.isServer = false;
    ho.waitWorkers = false;
    ho.timeout = std::chrono::milliseconds(5000);
    m.heartbeat_store = c10::make_intrusive<c10d::TCPStore>(m.host, ho);
  } catch (const c10::Error& e) {
    return Unavailable("distributed training: rank " + std::to_string(o.rank) + " at " + where +
                       ": not every rank joined within " + std::to_string(static_cast<int>(o.timeout_s)) + " s (" +
                       e.what_without_backtrace() + ")");
  } catch (const std::exception& e) {
    return Unavailable("distributed training: rank " + std::to_string(o.rank) + " at " + where +
                       ": not every rank joined within " + std::to_string(static_cast<int>(o.timeout_s)) + " s (" +
                       e.what() + ")");
  }
  const std::string key = "movedepth/heartbeat/" + std::to_string(o.rank);
  Impl* impl = d->impl_.get();
  impl->heartbeat = std::thread([impl, key] {
    int64_t beat = 0;
    while (!impl->stop) {
      try {
        const std::string v = std::to_string(++beat);
        impl->heartbeat_store->set(key, std::vector<uint8_t>(v.begin(), v.end()));
      } catch (const std::exception&) {
        return;  // the store (rank 0) is gone; the next collective reports it
      }
      for (int i = 0; i < 10 && !impl->stop; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  MOVEDEPTH_RETURN_IF_ERROR(d->Barrier());
  return d;
#endif
}

#ifdef USE_C10D_GLOO
#define MOVEDEPTH_COLLECTIVE(during, body)                          \
  try {                                                             \
    body;                                                           \
  } catch (const c10::Error& e) {                                   \
    return Failure(during, e.what_without_backtrace());             \
  } catch (const std::exception& e) {                               \
    return Failure(during, e.what());                               \
  }
#endif

Status Distributed::BroadcastFromRank0(const std::vector<torch::Tensor>& tensors, const std::string& during) {
  if (!active()) return Status::Ok();
#ifdef USE_C10D_GLOO
  torch::NoGradGuard no_grad;
  MOVEDEPTH_COLLECTIVE(during, {
    for (const torch::Tensor& t : tensors) {
      std::vector<torch::Tensor> v = {t.detach()};  // shares storage: rank 0's values land in place
      impl_->pg->broadcast(v)->wait();
    }
  });
#endif
  return Status::Ok();
}

Status Distributed::Broadcast(torch::nn::Module& model) {
  MOVEDEPTH_RETURN_IF_ERROR(BroadcastFromRank0(model.parameters(), "the initial broadcast of rank 0's weights"));
  return BroadcastBuffers(model);
}

Status Distributed::BroadcastBuffers(torch::nn::Module& model) {
  return BroadcastFromRank0(model.buffers(), "the buffer broadcast");
}

Status Distributed::AverageGradients(torch::nn::Module& model, double bucket_mb) {
  if (!active()) return Status::Ok();
#ifdef USE_C10D_GLOO
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> grads;
  for (const torch::Tensor& p : model.parameters()) {
    if (!p.requires_grad()) continue;
    if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);  // every rank sends the same layout
    grads.push_back(p.grad());
  }
  const int64_t bucket_elems = std::max<int64_t>(1, static_cast<int64_t>(bucket_mb * 1024 * 1024 / 4));
  MOVEDEPTH_COLLECTIVE("the gradient all-reduce", {
    size_t i = 0;
    while (i < grads.size()) {
      std::vector<torch::Tensor> bucket;
      int64_t n = 0;
      while (i < grads.size() && (bucket.empty() || n + grads[i].numel() <= bucket_elems)) {
        n += grads[i].numel();
        bucket.push_back(grads[i++]);
      }
      std::vector<torch::Tensor> flat = {torch::cat([&] {
        std::vector<torch::Tensor> f;
        for (const auto& g : bucket) f.push_back(g.reshape(-1));
        return f;
      }())};
      impl_->pg->allreduce(flat)->wait();
      flat[0].div_(world_);
      int64_t at = 0;
      for (auto& g : bucket) {
        g.copy_(flat[0].slice(0, at, at + g.numel()).view_as(g));
        at += g.numel();
      }
    }
  });
#endif
  return Status::Ok();
}

Result<double> Distributed::Sum(double v) {
  if (!active()) return v;
#ifdef USE_C10D_GLOO
  std::vector<torch::Tensor> t = {torch::full({1}, v, torch::kDouble)};
  MOVEDEPTH_COLLECTIVE("a scalar all-reduce", impl_->pg->allreduce(t)->wait());
  return t[0].item<double>();
#else
  return v;
#endif
}

Result<double> Distributed::Mean(double v) {
  MOVEDEPTH_ASSIGN_OR_RETURN(const double sum, Sum(v));
  return sum / world_;
}

Status Distributed::CheckIdentical(torch::nn::Module& model, double* fingerprint) {
  if (!active()) return Status::Ok();  // one process: nothing to compare
  torch::NoGradGuard no_grad;
  // Position-weighted sums of every parameter and buffer: any differing bit almost surely shows.
  double f = 0;
  int64_t k = 0;
  for (const auto& t : model.parameters()) {
    const torch::Tensor d = t.detach().reshape(-1).to(torch::kDouble);
    f += (d * torch::arange(1, d.numel() + 1, d.options()).mul_(1e-3).add_(++k)).sum().item<double>();
  }
  for (const auto& t : model.buffers()) {
    if (!t.is_floating_point()) continue;
    f += (t.detach().reshape(-1).to(torch::kDouble).sum().item<double>()) * (++k);
  }
  if (fingerprint) *fingerprint = f;
#ifdef USE_C10D_GLOO
  std::vector<torch::Tensor> lo = {torch::full({1}, f, torch::kDouble)}, hi = {torch::full({1}, f, torch::kDouble)};
  c10d::AllreduceOptions mn, mx;
  mn.reduceOp = c10d::ReduceOp::MIN;
  mx.reduceOp = c10d::ReduceOp::MAX;
  MOVEDEPTH_COLLECTIVE("the weight check", {
    impl_->pg->allreduce(lo, mn)->wait();
    impl_->pg->allreduce(hi, mx)->wait();
  });
  if (lo[0].item<double>() != hi[0].item<double>()) {
    std::ostringstream s;
    s.precision(17);
    s << "distributed training: the ranks' weights differ (fingerprints " << lo[0].item<double>() << " .. "
      << hi[0].item<double>() << "); stopped";
    return Internal(s.str());
  }
#endif
  return Status::Ok();
}

Status Distributed::Barrier() {
  if (!active()) return Status::Ok();
#ifdef USE_C10D_GLOO
  MOVEDEPTH_COLLECTIVE("a barrier", impl_->pg->barrier()->wait());
#endif
  return Status::Ok();
}

torch::Tensor Distributed::AllReduceSumAutograd(const torch::Tensor& t) {
#ifdef USE_C10D_GLOO
  return AllReduceSum::apply(t, active() ? impl_->pg.get() : nullptr);
#else
  return t;
#endif
}

Status Distributed::Failure(const std::string& during, const std::string& what) {
  std::string lost;
#ifdef USE_C10D_GLOO
  // Heartbeats that stop advancing name the lost ranks; an unreachable store means rank 0 is gone.
  auto read = [&](std::vector<int64_t>* beats) -> bool {
    try {
      impl_->store->setTimeout(std::chrono::milliseconds(3000));
      for (int r = 0; r < world_; ++r) {
        const std::string key = "movedepth/heartbeat/" + std::to_string(r);
        if (!impl_->store->check({key})) {
          beats->push_back(-1);
          continue;
        }
        const std::vector<uint8_t> v = impl_->store->get(key);
        beats->push_back(std::atoll(std::string(v.begin(), v.end()).c_str()));
      }
      return true;
    } catch (const std::exception&) {
      return false;
    }
  };
  std::vector<int64_t> a, b;
  if (!read(&a)) {
    lost = rank_ == 0 ? "its store" : "rank 0 (it hosts the store at " + impl_->host + ":" + std::to_string(impl_->port) + ")";
  } else {
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    if (!read(&b)) {
      lost = "rank 0 (it hosts the store at " + impl_->host + ":" + std::to_string(impl_->port) + ")";
    } else {
      for (int r = 0; r < world_; ++r) {
        if (r != rank_ && b[r] == a[r]) lost += (lost.empty() ? "rank " : ", rank ") + std::to_string(r);
      }
    }
  }
#endif
  return Unavailable("distributed training: rank " + std::to_string(rank_) + " of " + std::to_string(world_) + " lost " +
                 (lost.empty() ? std::string("a peer") : lost) + " during " + during + " (" + what + ")");
}

}  // namespace movedepth::net
