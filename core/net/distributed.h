// Internal: data-parallel training on LibTorch's c10d (TCPStore rendezvous, ProcessGroupGloo
// collectives). One object per process; world size 1 is a no-op group, so the trainer has one
// code path.
//
// Faults: every collective runs under DistributedOptions::timeout_s; a failure (a peer that died,
// a peer that never joined) becomes an error naming the lost rank, found from the heartbeats each
// rank writes to the store every second.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <string>

#include "movedepth/core/status.h"
#include "movedepth/net/training.h"
#include "networks.h"

namespace movedepth::net {

class Distributed {
 public:
  // Rendezvous at options.master (rank 0 hosts the store) and build the Gloo group. A rank that
  // does not join within timeout_s makes every joined rank fail with a message naming it.
  static Result<std::unique_ptr<Distributed>> Connect(const DistributedOptions& options);
  ~Distributed();

  int rank() const { return rank_; }
  int world() const { return world_; }
  bool active() const { return world_ > 1; }

  // Rank 0's parameters and buffers to every rank.
  Status Broadcast(torch::nn::Module& model);
  // Rank 0's buffers (batch norm running statistics) to every rank, as PyTorch's DDP does before
  // each forward when every rank keeps its own statistics.
  Status BroadcastBuffers(torch::nn::Module& model);
  // Gradients summed over ranks and divided by the world size, in buckets of about bucket_mb.
  Status AverageGradients(torch::nn::Module& model, double bucket_mb = 25.0);
  // The sum and the mean of `v` over ranks.
  Result<double> Sum(double v);
  Result<double> Mean(double v);
  // Every rank's weights are bit-identical (min == max of a fingerprint over ranks); `fingerprint`
  // receives this rank's value (untouched for one process).
  Status CheckIdentical(torch::nn::Module& model, double* fingerprint);
  Status Barrier();
  // Sum over ranks, differentiable (the gradient is summed over ranks too): SyncBatchNorm's
  // statistics. Throws c10::Error on a failed collective (inside autograd); the trainer turns
  // that into Failure().
  torch::Tensor AllReduceSumAutograd(const torch::Tensor& t);
  // A failed collective as an error naming the lost rank(s), `during` what.
  Status Failure(const std::string& during, const std::string& what);

 private:
  Distributed() = default;
  Status BroadcastFromRank0(const std::vector<torch::Tensor>& tensors, const std::string& during);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int rank_ = 0, world_ = 1;
};

// Process-wide: the group whose statistics SyncBatchNorm modules use in training mode (nullptr =
// each process its own statistics, the authors' behaviour). Set by the trainer.
void SetSyncBatchNormGroup(Distributed* group);
Distributed* SyncBatchNormGroup();

// Batch norm of `x` with statistics over every rank's batch (SyncBatchNormGroup() must be set),
// updating bn's running statistics as torch::nn::BatchNorm does.
torch::Tensor SyncBatchNormForward(SyncBatchNormImpl& bn, const torch::Tensor& x);

}  // namespace movedepth::net
