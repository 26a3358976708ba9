// A small work-sharing loop for coarse tasks (one sequence, one map tile): no pool, no OpenMP.
#pragma once

#include <cstddef>
#include <functional>

namespace movedepth {

// Calls fn(i) once for every i in [0, n), on min(threads, n) threads (the caller's among them),
// handing out indices in increasing order; returns when every call has returned. fn must not
// throw (turn exceptions into a Status inside it) and must synchronise what it shares.
void ParallelFor(size_t n, int threads, const std::function<void(size_t)>& fn);

}  // namespace movedepth
