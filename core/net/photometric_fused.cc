// The photometric error of spec §3.1 as one fused CPU kernel with an analytic backward pass.
//
// Per pixel and channel, over 3x3 windows with reflection padding: the SSIM term
// s = clamp((1 - n / d) / 2, 0, 1), n = (2 mx my + c1)(2 sxy + c2), d = (mx^2 + my^2 + c1)(sxx + syy + c2),
// and L = w mean_c(s) + (1 - w) mean_c |x - y|. The chain of ~25 ATen ops it replaces reads and
// writes the full tensors each time; here the window means of each plane come from separable
// running sums, one pass computes the loss, and one computes dL/dx from the window statistics: with m = E[x], e = E[x^2], c = E[xy] of a window,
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

// 3x3 window means of x, y, x^2, y^2, xy for every pixel of one h x w plane (reflection padding),
// by separable running sums: out[k] are 5 arrays of h * w.
void WindowMeans(const float* x, const float* y, int h, int w, const int* rows, const int* cols,
                 std::vector<float> out[5]) {
  const int w2 = w + 2, h2 = h + 2;
  std::vector<float> hs[5];
  for (auto& v : hs) v.assign(static_cast<size_t>(h2) * w, 0.0f);
  std::vector<float> row[5];
  for (auto& v : row) v.resize(w2);
  for (int r = 0; r < h2; ++r) {
    const int sr = rows[r] * w;
    for (int j = 0; j < w2; ++j) {
      const float a = x[sr + cols[j]], b = y[sr + cols[j]];
      row[0][j] = a, row[1][j] = b, row[2][j] = a * a, row[3][j] = b * b, row[4][j] = a * b;
    }
    for (int k = 0; k < 5; ++k) {
      float* o = hs[k].data() + static_cast<size_t>(r) * w;
      const float* v = row[k].data();
      for (int j = 0; j < w; ++j) o[j] = v[j] + v[j + 1] + v[j + 2];
    }
  }
  constexpr float ninth = 1.0f / 9;
  for (int k = 0; k < 5; ++k) {
    out[k].resize(static_cast<size_t>(h) * w);
    for (int i = 0; i < h; ++i) {
      const float* a = hs[k].data() + static_cast<size_t>(i) * w;
      float* o = out[k].data() + static_cast<size_t>(i) * w;
      for (int j = 0; j < w; ++j) o[j] = (a[j] + a[j + w] + a[j + 2 * w]) * ninth;
    }
  }
}

// For each padded position (r, s) of an (h + 2) x (w + 2) grid: the sum of g over the windows that
// contain it (windows at i = r-2..r, j = s-2..s), i.e. the adjoint of the 3x3 window sum.
void WindowAdjoint(const std::vector<float>& g, int h, int w, std::vector<float>& out) {
  const int w2 = w + 2, h2 = h + 2;
  std::vector<float> hs(static_cast<size_t>(h) * w2, 0.0f);
  for (int i = 0; i < h; ++i) {
    const float* gi = g.data() + static_cast<size_t>(i) * w;
    float* o = hs.data() + static_cast<size_t>(i) * w2;
    for (int s = 0; s < w2; ++s) {
      float acc = 0;
      for (int j = std::max(0, s - 2); j <= std::min(w - 1, s); ++j) acc += gi[j];
      o[s] = acc;
    }
  }
  out.assign(static_cast<size_t>(h2) * w2, 0.0f);
  for (int r = 0; r < h2; ++r) {
    float* o = out.data() + static_cast<size_t>(r) * w2;
    for (int i = std::max(0, r - 2); i <= std::min(h - 1, r); ++i) {
      const float* a = hs.data() + static_cast<size_t>(i) * w2;
      for (int s = 0; s < w2; ++s) o[s] += a[s];
    }
  }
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
    const float* px = x.data_ptr<float>();
    const float* py = y.data_ptr<float>();
    const float ws = static_cast<float>(w / c), wl = static_cast<float>((1 - w) / c);
    const int64_t plane = h * wd;
    // Per channel into its own plane (planes in parallel), then the mean over channels.
    torch::Tensor per = torch::empty({b, c, h, wd}, x.options());
    float* pp = per.data_ptr<float>();
    at::parallel_for(0, b * c, 1, [&](int64_t begin, int64_t end) {
      std::vector<float> m[5];
      for (int64_t bc = begin; bc < end; ++bc) {
        const float* xc = px + bc * plane;
        const float* yc = py + bc * plane;
        WindowMeans(xc, yc, static_cast<int>(h), static_cast<int>(wd), rows.data(), cols.data(), m);
        float* o = pp + bc * plane;
        for (int64_t i = 0; i < plane; ++i) {
          float s = Ssim(Window{m[0][i], m[1][i], m[2][i], m[3][i], m[4][i]}).s;
          s = std::min(std::max(s, 0.0f), 1.0f);
          o[i] = ws * s + wl * std::abs(xc[i] - yc[i]);
        }
      }
    });
    return per.sum(1, true);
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
      std::vector<float> m[5], gm(plane), ge(plane), gcv(plane), am, ae, ac, fm(plane), fe(plane), fc(plane);
      const int w2 = static_cast<int>(wd) + 2;
      for (int64_t bc = begin; bc < end; ++bc) {
        const int64_t bi = bc / c;
        const float* xc = px + bc * plane;
        const float* yc = py + bc * plane;
        const float* gc = pg + bi * plane;
        float* out = pgx + bc * plane;
        WindowMeans(xc, yc, static_cast<int>(h), static_cast<int>(wd), rows.data(), cols.data(), m);
        for (int64_t i = 0; i < plane; ++i) {
          const float up = gc[i];
          out[i] = up * wl * ((xc[i] > yc[i]) - (xc[i] < yc[i]));
          const Window t{m[0][i], m[1][i], m[2][i], m[3][i], m[4][i]};
          const Terms r = Ssim(t);
          if (r.s < 0 || r.s > 1) {  // clamped: no gradient (as ATen's clamp)
            gm[i] = ge[i] = gcv[i] = 0;
            continue;
          }
          const float k = up * ws / 9;
          const float sn = -0.5f / r.d, sd = 0.5f * r.n / (r.d * r.d);
          gm[i] = k * (sn * (2 * t.my * r.B - 2 * t.my * r.A) + sd * (2 * t.mx * r.D - 2 * t.mx * r.C));
          ge[i] = k * sd * r.C;
          gcv[i] = k * 2 * sn * r.A;
        }
        WindowAdjoint(gm, static_cast<int>(h), static_cast<int>(wd), am);
        WindowAdjoint(ge, static_cast<int>(h), static_cast<int>(wd), ae);
        WindowAdjoint(gcv, static_cast<int>(h), static_cast<int>(wd), ac);
        // Fold the padded grid onto the source pixels (reflection), then the chain rule per pixel.
        for (auto* v : {&fm, &fe, &fc}) std::fill(v->begin(), v->end(), 0.0f);
        for (int r = 0; r < h + 2; ++r) {
          for (int q = 0; q < w2; ++q) {
            const int64_t src = static_cast<int64_t>(rows[r]) * wd + cols[q], pad = static_cast<int64_t>(r) * w2 + q;
            fm[src] += am[pad], fe[src] += ae[pad], fc[src] += ac[pad];
          }
        }
        for (int64_t q = 0; q < plane; ++q) out[q] += fm[q] + 2 * xc[q] * fe[q] + yc[q] * fc[q];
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
