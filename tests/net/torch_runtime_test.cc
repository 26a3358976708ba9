#include <gtest/gtest.h>

#include "movedepth/net/torch_runtime.h"

namespace movedepth {
namespace {

TEST(TorchRuntime, ThreadsAreSetAndReported) {
  ConfigureTorchThreads(2);
  const TorchRuntimeInfo info = GetTorchRuntimeInfo();
  EXPECT_EQ(info.intra_op_threads, 2);
  EXPECT_FALSE(info.version.empty());
  ConfigureTorchThreads(1);
  EXPECT_EQ(GetTorchRuntimeInfo().intra_op_threads, 1);
}

}  // namespace
}  // namespace movedepth
