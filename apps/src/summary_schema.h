// Internal: the JSON form of summary.json's records (nlohmann stays out of public headers).
#pragma once

#include <nlohmann/json.hpp>

#include "movedepth/apps/output_layout.h"

namespace movedepth {

nlohmann::json SummaryInputToJson(const SummaryInput& input);

}  // namespace movedepth
