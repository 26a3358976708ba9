// The photometric error of spec §3.1 as one fused CPU kernel with an analytic backward pass.
//
// Per pixel and channel, over 3x3 windows with reflection padding: the SSIM term
// s = clamp((1 - n / d) / 2, 0, 1), n = (2 mx my + c1)(2 sxy + c2), d = (mx^2 + my^2 + c1)(sxx + syy + c2),
// and L = w mean_c(s) + (1 - w) mean_c |x - y|. The chain of ~25 ATen ops it replaces reads and
// writes the full tensors each time; here one pass per plane computes the loss, and one computes
// dL/dx from the window statistics: with m = E[x], e = E[x^2], c = E[xy] of a window,
//   ds/dm = S_n (2 my B - 2 my A) + S_d (2 mx D - 2 mx C),  ds/de = S_d C,  ds/dc = 2 S_n A,
// (A = 2 mx my + c1, B = 2 sxy + c2, C = mx^2 + my^2 + c1, D = sxx + syy + c2, S_n = -1 / 2d,
// S_d = n / 2d^2), and each pixel q collects (ds/dm + 2 x_q ds/de + y_q ds/dc) / 9 from every
// window it falls in (reflection padding folds the border windows back onto their pixels).
#include <ATen/Parallel.h>

#include <cmath>
#include <vector>

#include "losses.h"

namespace movedepth::net {
namespace {

constexpr float kC1 = 0.01f * 0.01f, kC2 = 0.03f * 0.03f;

inline int Reflect(int i, int n) { return i < 0 ? -i : (i >= n ? 2 * n - 2 - i : i); }

struct Window {
  float mx, my, exx, eyy, exy;
};

inline Window Stats(const float* x, const float* y, const int* rows, const int* cols, int yy, int xx, int w) {
  Window s{0, 0, 0, 0, 0};
  for (int dy = 0; dy < 3; ++dy) {
    const int r = rows[yy + dy] * w;
    for (int dx = 0; dx < 3; ++dx) {
      const int i = r + cols[xx + dx];
      const float a = x[i], b = y[i];
      s.mx += a, s.my += b, s.exx += a * a, s.eyy += b * b, s.exy += a * b;
    }
  }
  constexpr float k = 1.0f / 9;
  s.mx *= k, s.my *= k, s.exx *= k, s.eyy *= k, s.exy *= k;
  return s;
}

struct Terms {
  float A, B, C, D, n, d, s;
};

inline Terms Ssim(const Window& t) {
  Terms r;
  const float sxx = t.exx - t.mx * t.mx, syy = t.eyy - t.my * t.my, sxy = t.exy - t.mx * t.my;
  r.A = 2 * t.mx * t.my + kC1;
  r.B = 2 * sxy + kC2;
  r.C = t.mx * t.mx + t.my * t.my + kC1;
  r.D = sxx + syy + kC2;
  r.n = r.A * r.B;
  r.d = r.C * r.D;
  r.s = (1 - r.n / r.d) / 2;
  return r;
}

// Index maps of the padded coordinates (-1 .. n) to source indices.
std::vector<int> PadMap(int n) {
  std::vector<int> m(n + 2);
  for (int i = 0; i < n + 2; ++i) m[i] = Reflect(i - 1, n);
  return m;
}

class PhotometricFn : public torch::autograd::Function<PhotometricFn> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, torch::Tensor pred, torch::Tensor target,
                               double w) {
    const torch::Tensor x = pred.contiguous(), y = target.contiguous();
    const int64_t b = x.size(0), c = x.size(1), h = x.size(2), wd = x.size(3);
    ctx->save_for_backward({x, y});
    ctx->saved_data["w"] = w;
    const std::vector<int> rows = PadMap(static_cast<int>(h)), cols = PadMap(static_cast<int>(wd));
    torch::Tensor out = torch::zeros({b, 1, h, wd}, x.options());
    const float* px = x.data_ptr<float>();
    const float* py = y.data_ptr<float>();
    float* po = out.data_ptr<float>();
    const float ws = static_cast<float>(w / c), wl = static_cast<float>((1 - w) / c);
    const int64_t plane = h * wd;
    at::parallel_for(0, b * h, 1, [&](int64_t begin, int64_t end) {
      for (int64_t bi_y = begin; bi_y < end; ++bi_y) {
        const int64_t bi = bi_y / h;
        const int yy = static_cast<int>(bi_y % h);
        float* o = po + bi * plane + yy * wd;
        for (int64_t ci = 0; ci < c; ++ci) {
          const float* xc = px + (bi * c + ci) * plane;
          const float* yc = py + (bi * c + ci) * plane;
          for (int xx = 0; xx < wd; ++xx) {
            float s = Ssim(Stats(xc, yc, rows.data(), cols.data(), yy, xx, static_cast<int>(wd))).s;
            s = std::min(std::max(s, 0.0f), 1.0f);
            const int64_t i = yy * wd + xx;
            o[xx] += ws * s + wl * std::abs(xc[i] - yc[i]);
          }
        }
      }
    });
    return out;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor& x = saved[0];
    const torch::Tensor& y = saved[1];
    const double w = ctx->saved_data["w"].toDouble();
    const torch::Tensor g = grads[0].contiguous();
    const int64_t b = x.size(0), c = x.size(1), h = x.size(2), wd = x.size(3), plane = h * wd;
    const std::vector<int> rows = PadMap(static_cast<int>(h)), cols = PadMap(static_cast<int>(wd));
    torch::Tensor gx = torch::zeros_like(x);
    const float* px = x.data_ptr<float>();
    const float* py = y.data_ptr<float>();
    const float* pg = g.data_ptr<float>();
    float* pgx = gx.data_ptr<float>();
    const float ws = static_cast<float>(w / c), wl = static_cast<float>((1 - w) / c);
    at::parallel_for(0, b * c, 1, [&](int64_t begin, int64_t end) {
      std::vector<float> acc_m(plane), acc_e(plane), acc_c(plane);
      for (int64_t bc = begin; bc < end; ++bc) {
        const int64_t bi = bc / c;
        const float* xc = px + bc * plane;
        const float* yc = py + bc * plane;
        const float* gc = pg + bi * plane;
        float* out = pgx + bc * plane;
        std::fill(acc_m.begin(), acc_m.end(), 0.0f);
        std::fill(acc_e.begin(), acc_e.end(), 0.0f);
        std::fill(acc_c.begin(), acc_c.end(), 0.0f);
        for (int yy = 0; yy < h; ++yy) {
          for (int xx = 0; xx < wd; ++xx) {
            const int64_t i = yy * wd + xx;
            const float up = gc[i];
            out[i] += up * wl * ((xc[i] > yc[i]) - (xc[i] < yc[i]));
            const Window t = Stats(xc, yc, rows.data(), cols.data(), yy, xx, static_cast<int>(wd));
            const Terms r = Ssim(t);
            if (r.s < 0 || r.s > 1) continue;  // clamped: no gradient (as ATen's clamp)
            const float k = up * ws / 9;
            const float sn = -0.5f / r.d, sd = 0.5f * r.n / (r.d * r.d);
            const float dm = sn * (2 * t.my * r.B - 2 * t.my * r.A) + sd * (2 * t.mx * r.D - 2 * t.mx * r.C);
            const float de = sd * r.C, dc = 2 * sn * r.A;
            for (int dy = 0; dy < 3; ++dy) {
              const int64_t rr = rows[yy + dy] * wd;
              for (int dx = 0; dx < 3; ++dx) {
                const int64_t q = rr + cols[xx + dx];
                acc_m[q] += k * dm;
                acc_e[q] += k * de;
                acc_c[q] += k * dc;
              }
            }
          }
        }
        for (int64_t q = 0; q < plane; ++q) out[q] += acc_m[q] + 2 * xc[q] * acc_e[q] + yc[q] * acc_c[q];
      }
    });
    return {gx, torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

torch::Tensor PhotometricFused(const torch::Tensor& pred, const torch::Tensor& target, double ssim_weight) {
  return PhotometricFn::apply(pred, target, ssim_weight);
}

}  // namespace movedepth::net
