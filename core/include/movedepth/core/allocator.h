// Heap behaviour for the network's large, short-lived tensors.
//
// With glibc's defaults every forward of the 3-D UNet frees tens of megabytes that glibc hands back
// to the kernel (blocks above the mmap threshold are unmapped on free; the top of the heap is
// trimmed), and the next forward faults the same pages in again: measured on the `paper` profile,
// ~100 ms of a 250-470 ms pair and most of its run-to-run spread. ConfigureAllocator keeps freed
// memory in the process instead. Modes (MOVEDEPTH_MALLOC=..., read once at start-up):
//   "retain" (default) - M_MMAP_THRESHOLD 32 MiB (glibc's maximum), M_TRIM_THRESHOLD 1 GiB and
//                        M_TOP_PAD 256 MiB: blocks below 32 MiB come from the heap, and the heap is
//                        not trimmed below 1 GiB of free space at its top;
//   "top_pad"          - M_TOP_PAD 1 GiB only (what MALLOC_TOP_PAD_=1073741824 in the environment
//                        does);
//   "off"              - glibc's defaults.
// The price is resident memory: the peak of a forward stays mapped until the process exits
// (`movedepth bench` reports the peak RSS). Without glibc, or under a sanitizer's allocator, the
// calls change nothing and the mode reads "unsupported".
#pragma once

#include <string>

namespace movedepth {

// Applies the mode named by MOVEDEPTH_MALLOC (default "retain"); returns the mode applied, or
// "unsupported" / "unknown MOVEDEPTH_MALLOC '<value>' (glibc defaults kept)". Call once, early.
std::string ConfigureAllocator();

// The mode ConfigureAllocator applied ("not configured" before it ran).
const std::string& AllocatorMode();

}  // namespace movedepth
