// Internal: seeded procedural textures for the synthetic world (8-bit BGR). Each function draws
// only from `rng`, so a seed fixes every pixel.
#pragma once

#include <opencv2/core.hpp>

namespace movedepth::synth {

// Road cross-section texture: x spans the full road width (parking | lanes | parking); y spans
// `period_m` metres along the road. Dashed centre line, solid lane edges, asphalt grain.
cv::Mat AsphaltTexture(cv::RNG& rng, double lane_width_m, double parking_width_m, double period_m);
cv::Mat PavingTexture(cv::RNG& rng);       // sidewalk tiles, 1 texture = 2 m x 2 m
cv::Mat CurbTexture(cv::RNG& rng);         // concrete
cv::Mat GrassTexture(cv::RNG& rng);        // 1 texture = 4 m x 4 m
cv::Mat BrickTexture(cv::RNG& rng);        // 1 texture = 4 m x 3 m (one bay, one storey)
cv::Mat WindowFacadeTexture(cv::RNG& rng); // 1 texture = 4 m x 3 m
cv::Mat PosterFacadeTexture(cv::RNG& rng); // ground-floor shop fronts with signs, 4 m x 3 m
cv::Mat PlainTexture(cv::RNG& rng);        // textureless wall (uniform colour)
cv::Mat RepetitiveTexture(cv::RNG& rng);   // a fine periodic grid (ambiguous matching)
cv::Mat FoliageTexture(cv::RNG& rng);
cv::Mat BarkTexture(cv::RNG& rng);
cv::Mat MetalTexture(cv::RNG& rng);        // poles
cv::Mat CarTexture(cv::RNG& rng);          // body colour with panels; 1 texture = one car side
cv::Mat SkylineTexture(cv::RNG& rng);      // distant hills and sky for the backdrop cylinder
cv::Mat RoofTexture(cv::RNG& rng);

}  // namespace movedepth::synth
