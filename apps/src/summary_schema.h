// Internal: the JSON form of summary.json's records (nlohmann stays out of public headers).
#pragma once

#include <nlohmann/json.hpp>

#include "movedepth/apps/output_layout.h"
#include "movedepth/core/cpu_info.h"

namespace movedepth {

nlohmann::json SummaryInputToJson(const SummaryInput& input);

// {"model", "avx2", "avx512f", "avx512_bf16"}: the `cpu` record of summary.json and bench's JSON.
nlohmann::json CpuToJson(const CpuInfo& cpu);

}  // namespace movedepth
