#include "textures.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

namespace movedepth::synth {
namespace {

constexpr int kSize = 512;

cv::Vec3b Jitter(cv::RNG& rng, cv::Vec3b c, int amount) {
  cv::Vec3b out;
  for (int i = 0; i < 3; ++i) out[i] = cv::saturate_cast<uchar>(c[i] + rng.uniform(-amount, amount + 1));
  return out;
}

// Adds per-pixel grain plus a coarser blotch layer (multi-scale detail for photometric matching).
void AddGrain(cv::RNG& rng, cv::Mat& img, double fine, double coarse) {
  cv::Mat noise(img.size(), CV_32F);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, fine);
  cv::Mat blotch(img.rows / 16, img.cols / 16, CV_32F);
  rng.fill(blotch, cv::RNG::NORMAL, 0.0, coarse);
  cv::Mat blotch_up;
  cv::resize(blotch, blotch_up, img.size(), 0, 0, cv::INTER_CUBIC);
  noise += blotch_up;
  for (int r = 0; r < img.rows; ++r) {
    for (int c = 0; c < img.cols; ++c) {
      cv::Vec3b& p = img.at<cv::Vec3b>(r, c);
      const float n = noise.at<float>(r, c);
      for (int k = 0; k < 3; ++k) p[k] = cv::saturate_cast<uchar>(p[k] + n);
    }
  }
}

cv::Mat Filled(cv::Vec3b c) { return cv::Mat(kSize, kSize, CV_8UC3, cv::Scalar(c[0], c[1], c[2])); }

cv::Vec3b RandomColor(cv::RNG& rng, int lo, int hi) {
  return cv::Vec3b(rng.uniform(lo, hi), rng.uniform(lo, hi), rng.uniform(lo, hi));
}

void RandomText(cv::RNG& rng, cv::Mat& img, cv::Rect box, cv::Vec3b color) {
  static const char* kWords[] = {"CAFE", "BAR", "HOTEL", "SALE", "PIZZA", "BANK", "SHOP",
                                 "BOOKS", "TAXI", "OPEN", "MARKT", "APOTHEKE", "BIO", "KIOSK"};
  const std::string word = kWords[rng.uniform(0, 14)];
  const double scale = box.height / 40.0;
  int base = 0;
  const cv::Size sz = cv::getTextSize(word, cv::FONT_HERSHEY_DUPLEX, scale, 2, &base);
  const cv::Point org(box.x + std::max(2, (box.width - sz.width) / 2), box.y + (box.height + sz.height) / 2);
  cv::putText(img, word, org, cv::FONT_HERSHEY_DUPLEX, scale, cv::Scalar(color[0], color[1], color[2]),
              2, cv::LINE_AA);
}

}  // namespace

cv::Mat AsphaltTexture(cv::RNG& rng, double lane_w, double park_w, double period_m) {
  const double width_m = 2 * lane_w + 2 * park_w;
  cv::Mat img = Filled(Jitter(rng, cv::Vec3b(72, 74, 78), 6));
  AddGrain(rng, img, 14.0, 8.0);
  // Speckles of lighter aggregate.
  for (int i = 0; i < 6000; ++i) {
    const cv::Point p(rng.uniform(0, kSize), rng.uniform(0, kSize));
    img.at<cv::Vec3b>(p) = Jitter(rng, cv::Vec3b(140, 140, 140), 30);
  }
  const double px_per_m_x = kSize / width_m, px_per_m_y = kSize / period_m;
  auto line_x = [&](double x_m, double w_m, double y0_m, double y1_m) {
    const int x0 = static_cast<int>((x_m - w_m / 2) * px_per_m_x);
    const int x1 = static_cast<int>((x_m + w_m / 2) * px_per_m_x);
    cv::rectangle(img, cv::Point(x0, static_cast<int>(y0_m * px_per_m_y)),
                  cv::Point(x1, static_cast<int>(y1_m * px_per_m_y)), cv::Scalar(225, 228, 230),
                  cv::FILLED);
  };
  const double centre = width_m / 2;
  line_x(centre, 0.15, 0.0, period_m * 0.5);               // dashed centre line
  line_x(park_w, 0.12, 0.0, period_m);                      // lane edges
  line_x(width_m - park_w, 0.12, 0.0, period_m);
  // Worn paint and grain on top of the markings.
  AddGrain(rng, img, 6.0, 3.0);
  return img;
}

cv::Mat PavingTexture(cv::RNG& rng) {
  cv::Mat img = Filled(cv::Vec3b(150, 155, 160));
  const int tiles = 4;  // 0.5 m tiles
  const int t = kSize / tiles;
  for (int r = 0; r < tiles; ++r)
    for (int c = 0; c < tiles; ++c)
      cv::rectangle(img, cv::Rect(c * t + 2, r * t + 2, t - 4, t - 4),
                    cv::Scalar(Jitter(rng, cv::Vec3b(160, 166, 172), 18)), cv::FILLED);
  AddGrain(rng, img, 10.0, 6.0);
  return img;
}

cv::Mat CurbTexture(cv::RNG& rng) {
  cv::Mat img = Filled(cv::Vec3b(175, 178, 180));
  AddGrain(rng, img, 12.0, 8.0);
  return img;
}

cv::Mat GrassTexture(cv::RNG& rng) {
  cv::Mat img = Filled(cv::Vec3b(50, 120, 70));
  for (int i = 0; i < 20000; ++i) {
    const cv::Point p(rng.uniform(0, kSize), rng.uniform(0, kSize));
    const cv::Point q = p + cv::Point(rng.uniform(-2, 3), rng.uniform(-6, 1));
    cv::line(img, p, q, cv::Scalar(Jitter(rng, cv::Vec3b(40, 140, 80), 35)), 1);
  }
  AddGrain(rng, img, 8.0, 10.0);
  return img;
}

cv::Mat BrickTexture(cv::RNG& rng) {
  const cv::Vec3b mortar = Jitter(rng, cv::Vec3b(170, 180, 190), 15);
  const cv::Vec3b brick = Jitter(rng, cv::Vec3b(50, 70, 150), 25);
  cv::Mat img = Filled(mortar);
  const int rows = 40, bw = kSize / 16;  // 3 m / 40 rows = 7.5 cm bricks, 25 cm long
  const int bh = kSize / rows;
  for (int r = 0; r < rows; ++r) {
    const int offset = (r % 2) * bw / 2;
    for (int c = -1; c < kSize / bw + 1; ++c) {
      cv::rectangle(img, cv::Rect(c * bw + offset + 1, r * bh + 1, bw - 2, bh - 2),
                    cv::Scalar(Jitter(rng, brick, 22)), cv::FILLED);
    }
  }
  AddGrain(rng, img, 9.0, 5.0);
  return img;
}

cv::Mat WindowFacadeTexture(cv::RNG& rng) {
  cv::Mat img = Filled(Jitter(rng, cv::Vec3b(150, 170, 190), 40));
  AddGrain(rng, img, 8.0, 6.0);
  // One window per bay: frame, glass with reflections, sill.
  const cv::Rect win(kSize * 0.25, kSize * 0.2, kSize * 0.5, kSize * 0.55);
  cv::rectangle(img, win + cv::Size(16, 16) - cv::Point(8, 8), cv::Scalar(235, 235, 235), cv::FILLED);
  const bool lit = rng.uniform(0, 4) == 0;
  cv::Mat glass = img(win);
  glass.setTo(lit ? cv::Scalar(120, 200, 230) : cv::Scalar(Jitter(rng, cv::Vec3b(90, 70, 50), 15)));
  for (int i = 0; i < 5; ++i) {
    cv::line(glass, cv::Point(rng.uniform(0, win.width), 0), cv::Point(rng.uniform(0, win.width), win.height),
             cv::Scalar(Jitter(rng, cv::Vec3b(150, 140, 130), 30)), rng.uniform(2, 10));
  }
  cv::line(glass, cv::Point(win.width / 2, 0), cv::Point(win.width / 2, win.height), cv::Scalar(235, 235, 235), 8);
  cv::line(glass, cv::Point(0, win.height / 3), cv::Point(win.width, win.height / 3), cv::Scalar(235, 235, 235), 8);
  cv::rectangle(img, cv::Rect(win.x - 20, win.y + win.height + 6, win.width + 40, 14),
                cv::Scalar(200, 200, 205), cv::FILLED);
  AddGrain(rng, img, 4.0, 0.0);
  return img;
}

cv::Mat PosterFacadeTexture(cv::RNG& rng) {
  cv::Mat img = Filled(Jitter(rng, cv::Vec3b(120, 130, 140), 40));
  AddGrain(rng, img, 8.0, 6.0);
  // Shop window and a sign board with text, plus a poster.
  cv::rectangle(img, cv::Rect(30, 200, 300, 300), cv::Scalar(Jitter(rng, cv::Vec3b(70, 60, 40), 20)), cv::FILLED);
  for (int i = 0; i < 12; ++i) {
    cv::rectangle(img, cv::Rect(40 + rng.uniform(0, 260), 260 + rng.uniform(0, 200), rng.uniform(10, 40),
                                rng.uniform(20, 40)),
                  cv::Scalar(RandomColor(rng, 60, 255)), cv::FILLED);
  }
  const cv::Rect sign(20, 60, 470, 110);
  cv::rectangle(img, sign, cv::Scalar(RandomColor(rng, 20, 255)), cv::FILLED);
  RandomText(rng, img, sign, RandomColor(rng, 0, 255));
  const cv::Rect poster(360, 220, 130, 200);
  cv::rectangle(img, poster, cv::Scalar(RandomColor(rng, 100, 255)), cv::FILLED);
  for (int i = 0; i < 6; ++i) {
    cv::circle(img, cv::Point(poster.x + rng.uniform(10, 120), poster.y + rng.uniform(10, 190)),
               rng.uniform(8, 30), cv::Scalar(RandomColor(rng, 0, 255)), cv::FILLED, cv::LINE_AA);
  }
  RandomText(rng, img, cv::Rect(poster.x, poster.y + 140, poster.width, 40), RandomColor(rng, 0, 80));
  AddGrain(rng, img, 4.0, 0.0);
  return img;
}

cv::Mat PlainTexture(cv::RNG& rng) { return Filled(RandomColor(rng, 150, 235)); }

cv::Mat RepetitiveTexture(cv::RNG& rng) {
  const cv::Vec3b a = RandomColor(rng, 40, 120), b = RandomColor(rng, 160, 240);
  cv::Mat img = Filled(a);
  const int period = 16;  // 12.5 cm cells: strongly periodic, a trap for matching
  for (int r = 0; r < kSize; r += period)
    for (int c = 0; c < kSize; c += period)
      cv::rectangle(img, cv::Rect(c + 3, r + 3, period - 6, period - 6), cv::Scalar(b[0], b[1], b[2]), cv::FILLED);
  return img;
}

cv::Mat FoliageTexture(cv::RNG& rng) {
  cv::Mat img = Filled(cv::Vec3b(30, 80, 40));
  for (int i = 0; i < 3000; ++i) {
    cv::circle(img, cv::Point(rng.uniform(0, kSize), rng.uniform(0, kSize)), rng.uniform(3, 12),
               cv::Scalar(Jitter(rng, cv::Vec3b(40, 130, 60), 40)), cv::FILLED);
  }
  AddGrain(rng, img, 10.0, 8.0);
  return img;
}

cv::Mat BarkTexture(cv::RNG& rng) {
  cv::Mat img = Filled(cv::Vec3b(40, 60, 80));
  for (int i = 0; i < 400; ++i) {
    const int x = rng.uniform(0, kSize);
    cv::line(img, cv::Point(x, 0), cv::Point(x + rng.uniform(-20, 20), kSize),
             cv::Scalar(Jitter(rng, cv::Vec3b(30, 45, 60), 15)), rng.uniform(1, 4));
  }
  AddGrain(rng, img, 10.0, 5.0);
  return img;
}

cv::Mat MetalTexture(cv::RNG& rng) {
  cv::Mat img = Filled(cv::Vec3b(110, 110, 105));
  AddGrain(rng, img, 6.0, 10.0);
  return img;
}

cv::Mat CarTexture(cv::RNG& rng) {
  const cv::Vec3b body = RandomColor(rng, 20, 230);
  cv::Mat img = Filled(body);
  AddGrain(rng, img, 5.0, 4.0);
  // Panel seams, handles, a number plate band and a dark window band at the top.
  cv::rectangle(img, cv::Rect(0, 0, kSize, kSize / 3), cv::Scalar(50, 40, 35), cv::FILLED);
  for (int i = 0; i < 4; ++i) {
    const int x = kSize / 4 * i + rng.uniform(0, 20);
    cv::line(img, cv::Point(x, kSize / 3), cv::Point(x, kSize), cv::Scalar(Jitter(rng, body, 60)), 3);
  }
  cv::rectangle(img, cv::Rect(kSize / 2 - 60, kSize * 3 / 4, 120, 30), cv::Scalar(235, 235, 235), cv::FILLED);
  RandomText(rng, img, cv::Rect(kSize / 2 - 60, kSize * 3 / 4, 120, 30), cv::Vec3b(20, 20, 20));
  AddGrain(rng, img, 3.0, 0.0);
  return img;
}

cv::Mat SkylineTexture(cv::RNG& rng) {
  cv::Mat img(kSize, kSize * 4, CV_8UC3);
  for (int r = 0; r < img.rows; ++r) {
    const double t = static_cast<double>(r) / img.rows;  // row 0 = texture v 0 = bottom
    img.row(r).setTo(cv::Scalar(200 + 40 * t, 170 + 40 * t, 140 + 30 * t));
  }
  // Hills in the lower part, clouds above.
  std::vector<cv::Point> hill;
  hill.emplace_back(0, 0);
  for (int x = 0; x <= img.cols; x += 32) hill.emplace_back(x, 120 + rng.uniform(0, 90));
  hill.emplace_back(img.cols, 0);
  cv::fillPoly(img, std::vector<std::vector<cv::Point>>{hill}, cv::Scalar(70, 110, 90), cv::LINE_AA);
  for (int i = 0; i < 40; ++i) {
    cv::ellipse(img, cv::Point(rng.uniform(0, img.cols), rng.uniform(280, 480)),
                cv::Size(rng.uniform(30, 120), rng.uniform(8, 25)), 0, 0, 360,
                cv::Scalar(245, 245, 245), cv::FILLED, cv::LINE_AA);
  }
  AddGrain(rng, img, 4.0, 6.0);
  return img;
}

cv::Mat RoofTexture(cv::RNG& rng) {
  cv::Mat img = Filled(Jitter(rng, cv::Vec3b(60, 60, 110), 20));
  AddGrain(rng, img, 10.0, 8.0);
  return img;
}

}  // namespace movedepth::synth
