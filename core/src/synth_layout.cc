#include "movedepth/core/synth_layout.h"

#include <cstdio>

namespace movedepth::synth_layout {

std::string FrameName(int index, const char* ext) {
  char b[48];
  std::snprintf(b, sizeof(b), "%010d.%s", index, ext);
  return b;
}

}  // namespace movedepth::synth_layout
