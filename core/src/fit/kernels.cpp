// SPDX-License-Identifier: BSD-3-Clause
// The per-point kernels (kernels.hpp) and every pass that runs them, in one translation
// unit so that the always-inline kernels inline into each pass; and algebraic_error.
#include "kernels.hpp"

#include <algorithm>
#include <cmath>

#include "internal.hpp"
#include "sqpose/core/detail/kernel_clones.hpp"
#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/core/math/fast_math.hpp"

namespace sqpose::fit {
namespace {

using fastmath::fast_expf;
using fastmath::fast_log1p_unitf;
using fastmath::fast_logf;

constexpr float kTiny = 1e-12f;     // |x|/a floor: keeps logs finite at the axes
constexpr float kGmax = 1e8f;       // F^e1 cap: far points stop contributing gradient

/// What both kernels compute of a point q (superquadric frame): X, Y, Z = |q|/a floored,
/// their logs, and log F by log-sum-exp: F = f1 + f2, f1 = u^(e2/e1), u = A + B,
/// A = X^(2/e2), B = Y^(2/e2), f2 = Z^(2/e1), with log(a + b) = max + log(1 + e^-|log a -
/// log b|). Three exps and five logs instead of five of each; the derivatives need only the
/// shares A/u, B/u, f1/F, f2/F (shares()), and nothing overflows (A, u, F are never formed).
struct LogF {
  float X, Y, Z, lX, lY, lZ, hA, hB, d1, lu, h1, h2, d2, lF;
  /// A/u, B/u, f1/F, f2/F.
  [[gnu::always_inline]] void shares(float& wA, float& wB, float& w1, float& w2) const {
    const float s1 = 1.0f / (1.0f + d1), s2 = 1.0f / (1.0f + d2);
    wA = hA >= hB ? s1 : d1 * s1;
    wB = hA >= hB ? d1 * s1 : s1;
    w1 = h1 >= h2 ? s2 : d2 * s2;
    w2 = h1 >= h2 ? d2 * s2 : s2;
  }
};

[[gnu::always_inline]] inline LogF log_f(float qx, float qy, float qz, float ia1, float ia2, float ia3, float p1,
                                         float p2, float r21) {
  LogF f;
  f.X = std::max(std::abs(qx) * ia1, kTiny);
  f.Y = std::max(std::abs(qy) * ia2, kTiny);
  f.Z = std::max(std::abs(qz) * ia3, kTiny);
  f.lX = fast_logf(f.X);
  f.lY = fast_logf(f.Y);
  f.lZ = fast_logf(f.Z);
  f.hA = p2 * f.lX;
  f.hB = p2 * f.lY;
  f.d1 = fast_expf(-std::abs(f.hA - f.hB));
  f.lu = std::max(f.hA, f.hB) + fast_log1p_unitf(f.d1);
  f.h1 = r21 * f.lu;
  f.h2 = p1 * f.lZ;
  f.d2 = fast_expf(-std::abs(f.h1 - f.h2));
  f.lF = std::max(f.h1, f.h2) + fast_log1p_unitf(f.d2);
  return f;
}

/// Residuals of points [0, m) of a block: r = vol * (min(F^e1, Gmax) - 1).
/// With `jac`, also the 11 partial derivatives in rows 0..10 of `out` (row 11 = r);
/// the rotation derivative is for R <- R Exp(dw), the translation one for t <- t + dt.
template <bool kJacobian>
[[gnu::always_inline]] inline void kernel(const KernelParams& k, const float* __restrict px, const float* __restrict py,
                   const float* __restrict pz, int m, float (*__restrict out)[kBlock]) {
  const float e1 = k.e1, e2 = k.e2;
  const float p1 = 2.0f / e1, p2 = 2.0f / e2, r21 = e2 / e1;
  const float inv_e1 = 1.0f / e1;
  const float de2_p = -2.0f / (e2 * e2), de1_p = -2.0f / (e1 * e1), de1_r = -e2 / (e1 * e1);
  const float ia1 = k.inv_a[0], ia2 = k.inv_a[1], ia3 = k.inv_a[2];
  const float R00 = k.R[0], R01 = k.R[1], R02 = k.R[2], R10 = k.R[3], R11 = k.R[4], R12 = k.R[5],
              R20 = k.R[6], R21 = k.R[7], R22 = k.R[8];
  const float t0 = k.t[0], t1 = k.t[1], t2 = k.t[2], vol = k.vol;
  for (int i = 0; i < m; ++i) {
    const float dx = px[i] - t0, dy = py[i] - t1, dz = pz[i] - t2;
    // q = R^T (p - t)
    const float qx = R00 * dx + R10 * dy + R20 * dz;
    const float qy = R01 * dx + R11 * dy + R21 * dz;
    const float qz = R02 * dx + R12 * dy + R22 * dz;
    const LogF f = log_f(qx, qy, qz, ia1, ia2, ia3, p1, p2, r21);
    const float X = f.X, Y = f.Y, Z = f.Z, lX = f.lX, lY = f.lY, lZ = f.lZ, lu = f.lu, lF = f.lF;
    const float Graw = fast_expf(e1 * lF);
    const bool capped = Graw > kGmax;
    const float G = capped ? kGmax : Graw;
    out[11][i] = vol * (G - 1.0f);
    if constexpr (kJacobian) {
      const float live = capped ? 0.0f : vol;  // no gradient beyond the cap
      float wA, wB, w1, w2;
      f.shares(wA, wB, w1, w2);
      // X dG/dX etc.: dG/dlog F = e1 G, dlog F/dlog u = r21 w1, dlog u/dlog X = p2 wA.
      const float eG = e1 * G;
      const float gXX = eG * r21 * w1 * p2 * wA;
      const float gYY = eG * r21 * w1 * p2 * wB;
      const float gZZ = eG * w2 * p1;
      // dr/dq (q in the superquadric frame): dG/dX = gXX / X, 1/X from one reciprocal of
      // XYZ (a normal float: X, Y, Z >= kTiny and bounded by the fit's box).
      const float inv_xyz = 1.0f / (X * Y * Z);
      const float gqx = live * gXX * ((Y * Z) * inv_xyz) * ia1 * (qx < 0.0f ? -1.0f : 1.0f);
      const float gqy = live * gYY * ((X * Z) * inv_xyz) * ia2 * (qy < 0.0f ? -1.0f : 1.0f);
      const float gqz = live * gZZ * ((X * Y) * inv_xyz) * ia3 * (qz < 0.0f ? -1.0f : 1.0f);
      // sizes: dX/da1 = -X/a1; the volume factor adds (G - 1) vol / (2 a_k)
      const float half_r = capped ? 0.0f : 0.5f * vol * (G - 1.0f);
      out[0][i] = (-live * gXX + half_r) * ia1;
      out[1][i] = (-live * gYY + half_r) * ia2;
      out[2][i] = (-live * gZZ + half_r) * ia3;
      // exponents: dlog u/de2 = de2_p (wA lX + wB lY), dlog f1/de2 = lu / e1 + r21 dlog u/de2,
      // dlog F/de1 = w1 lu de1_r + w2 lZ de1_p
      out[4][i] = live * eG * w1 * (lu * inv_e1 + r21 * de2_p * (wA * lX + wB * lY));
      out[3][i] = live * G * (lF + e1 * (w1 * lu * de1_r + w2 * lZ * de1_p));
      // rotation: dr/dw = g x q
      out[5][i] = gqy * qz - gqz * qy;
      out[6][i] = gqz * qx - gqx * qz;
      out[7][i] = gqx * qy - gqy * qx;
      // translation: dr/dt = -R g
      out[8][i] = -(R00 * gqx + R01 * gqy + R02 * gqz);
      out[9][i] = -(R10 * gqx + R11 * gqy + R12 * gqz);
      out[10][i] = -(R20 * gqx + R21 * gqy + R22 * gqz);
    }
  }
}

/// Radial (geometric) residuals of points [0, m) of a block, in the units of the points:
/// r = |q| - rho, rho = |q| F^(-e1/2) the distance from the centre to the surface along
/// the ray through q (Whaite & Ferrie 1991; EMS, Liu et al. 2022), times the size factor
/// k.vol (abar^k for the sized residual; 1, with k.dlv 0, for the plain radial one). No
/// cap. With `kJacobian`, also the 11 partial derivatives as kernel(): with D = e1 log F,
/// dr/dtheta = d|q|/dtheta - rho (d log|q|/dtheta - dD/dtheta / 2), times vol, plus r dvol
/// for the sizes.
template <bool kJacobian>
[[gnu::always_inline]] inline void radial_kernel(const KernelParams& k, const float* __restrict px,
                                                 const float* __restrict py, const float* __restrict pz, int m,
                                                 float (*__restrict out)[kBlock]) {
  const float e1 = k.e1, e2 = k.e2;
  const float p1 = 2.0f / e1, p2 = 2.0f / e2, r21 = e2 / e1;
  const float inv_e1 = 1.0f / e1;
  const float de2_p = -2.0f / (e2 * e2), de1_p = -2.0f / (e1 * e1), de1_r = -e2 / (e1 * e1);
  const float ia1 = k.inv_a[0], ia2 = k.inv_a[1], ia3 = k.inv_a[2];
  const float R00 = k.R[0], R01 = k.R[1], R02 = k.R[2], R10 = k.R[3], R11 = k.R[4], R12 = k.R[5],
              R20 = k.R[6], R21 = k.R[7], R22 = k.R[8];
  const float t0 = k.t[0], t1 = k.t[1], t2 = k.t[2], vol = k.vol;
  const float dlv = k.dlv;
  for (int i = 0; i < m; ++i) {
    const float dx = px[i] - t0, dy = py[i] - t1, dz = pz[i] - t2;
    const float qx = R00 * dx + R10 * dy + R20 * dz;
    const float qy = R01 * dx + R11 * dy + R21 * dz;
    const float qz = R02 * dx + R12 * dy + R22 * dz;
    const LogF f = log_f(qx, qy, qz, ia1, ia2, ia3, p1, p2, r21);
    const float X = f.X, Y = f.Y, Z = f.Z, lX = f.lX, lY = f.lY, lZ = f.lZ, lu = f.lu, lF = f.lF;
    const float q2 = std::max(qx * qx + qy * qy + qz * qz, kTiny * kTiny);
    const float nq = std::sqrt(q2);
    const float rho = fast_expf(fast_logf(nq) - 0.5f * e1 * lF);
    const float r = nq - rho;
    out[11][i] = vol * r;
    if constexpr (kJacobian) {
      float wA, wB, w1, w2;
      f.shares(wA, wB, w1, w2);
      // dD/dlog X etc.
      const float DX = e1 * r21 * w1 * p2 * wA, DY = e1 * r21 * w1 * p2 * wB, DZ = e1 * w2 * p1;
      const float hr = 0.5f * vol * rho;  // the size factor scales every derivative of r
      // sizes (dlog X/da1 = -1/a1) and exponents: only rho depends on them, and the size
      // factor: d vol / d a_i = vol dlv
      const float vr = vol * r * dlv;
      out[0][i] = vr - hr * DX * ia1;
      out[1][i] = vr - hr * DY * ia2;
      out[2][i] = vr - hr * DZ * ia3;
      out[4][i] = hr * e1 * w1 * (lu * inv_e1 + r21 * de2_p * (wA * lX + wB * lY));
      out[3][i] = hr * (lF + e1 * (w1 * lu * de1_r + w2 * lZ * de1_p));
      // dr/dq = (r / |q|^2) q + (rho / 2) grad D; grad D = (DX / qx, DY / qy, DZ / qz)
      const float inv_xyz = 1.0f / (X * Y * Z);
      const float gDx = hr * DX * ((Y * Z) * inv_xyz) * ia1 * (qx < 0.0f ? -1.0f : 1.0f);
      const float gDy = hr * DY * ((X * Z) * inv_xyz) * ia2 * (qy < 0.0f ? -1.0f : 1.0f);
      const float gDz = hr * DZ * ((X * Y) * inv_xyz) * ia3 * (qz < 0.0f ? -1.0f : 1.0f);
      const float c = vol * r / q2;
      const float gqx = c * qx + gDx, gqy = c * qy + gDy, gqz = c * qz + gDz;
      // rotation: dr/dw = g x q, where the radial part of g drops out
      out[5][i] = gDy * qz - gDz * qy;
      out[6][i] = gDz * qx - gDx * qz;
      out[7][i] = gDx * qy - gDy * qx;
      out[8][i] = -(R00 * gqx + R01 * gqy + R02 * gqz);
      out[9][i] = -(R10 * gqx + R11 * gqy + R12 * gqz);
      out[10][i] = -(R20 * gqx + R21 * gqy + R22 * gqz);
    }
  }
}

/// sum_i a[i] b[i] over one block, in float over 8 independent lanes: vectorises without
/// reassociating anything, so results are the same on every target.
[[gnu::always_inline]] inline double lane_dot(const float* a, const float* b, int m8 = kBlock) {
  float lane[8] = {};
  for (int i = 0; i < m8; i += 8)
    for (int l = 0; l < 8; ++l) lane[l] += a[i + l] * b[i + l];
  return static_cast<double>(((lane[0] + lane[1]) + (lane[2] + lane[3])) +
                             ((lane[4] + lane[5]) + (lane[6] + lane[7])));
}

/// Returns sum w rho(r) over the block's m residuals (weights w, or 1) and, when `scale`
/// is given, fills it with sqrt(w rho'(r)): scaling J and r by it gives the Gauss-Newton
/// normal equations of 0.5 sum w rho(r).
[[gnu::always_inline]] inline double block_loss(const float* r, const float* w, int m, const Loss& loss,
                                                float* scale) {
  // Branch-free loops (the loss is fixed per call) so each vectorises.
  float total = 0.0f;
  if (loss.two_s2 > 0.0f) {
    const float inv = 1.0f / loss.two_s2, kappa = loss.kappa;
    const float base = fast_logf(1.0f + kappa);
    for (int i = 0; i < m; ++i) {
      const float wi = w ? w[i] : 1.0f;
      const float g = fast_expf(-r[i] * r[i] * inv);
      total += wi * loss.two_s2 * (base - fast_logf(g + kappa));
      if (scale) scale[i] = std::sqrt(wi * g / (g + kappa));
    }
  } else if (loss.c2 > 0.0f) {
    const float c2 = loss.c2, inv_c2 = 1.0f / c2;
    for (int i = 0; i < m; ++i) {
      const float wi = w ? w[i] : 1.0f;
      const float q = r[i] * r[i] * inv_c2;
      total += wi * c2 * fast_logf(1.0f + q);
      if (scale) scale[i] = std::sqrt(wi / (1.0f + q));
    }
  } else {
    for (int i = 0; i < m; ++i) {
      const float wi = w ? w[i] : 1.0f;
      total += wi * r[i] * r[i];
      if (scale) scale[i] = std::sqrt(wi);
    }
  }
  return static_cast<double>(total);
}

/// 0.5 sum w rho(r) is returned; acc gets [J r]^T [J r] (12 x 12, upper triangle) of the
/// rows scaled by sqrt(w rho'), summed per block (lane_dot), then in double.
template <bool kRadial>
[[gnu::always_inline]] inline double normal_equations_impl(const KernelParams& k, const PointSet& set,
                                                           const Loss& loss, double (&acc)[12][12]) {
  alignas(64) float out[12][kBlock];
  alignas(64) float scale[kBlock];
  for (auto& row : acc)
    for (double& v : row) v = 0.0;
  double cost = 0.0;
  for (std::size_t b = 0; b < set.n; b += kBlock) {
    const int m = static_cast<int>(std::min<std::size_t>(kBlock, set.n - b));
    if constexpr (kRadial)
      radial_kernel<true>(k, set.x + b, set.y + b, set.z + b, m, out);
    else
      kernel<true>(k, set.x + b, set.y + b, set.z + b, m, out);
    cost += 0.5 * block_loss(out[11], set.w ? set.w + b : nullptr, m, loss, scale);
    const int m8 = (m + 7) & ~7;  // whole lanes; the padding is zeroed
    for (int r = 0; r < 12; ++r) {
      for (int i = 0; i < m; ++i) out[r][i] *= scale[i];
      for (int i = m; i < m8; ++i) out[r][i] = 0.0f;
    }
    if (m8 == kBlock) {
      for (int r = 0; r < 12; ++r)
        for (int c = r; c < 12; ++c) acc[r][c] += lane_dot(out[r], out[c]);
    } else {
      for (int r = 0; r < 12; ++r)
        for (int c = r; c < 12; ++c) acc[r][c] += lane_dot(out[r], out[c], m8);
    }
  }
  return cost;
}

}  // namespace

SQPOSE_KERNEL_CLONES
double normal_equations(const KernelParams& k, const PointSet& set, const Loss& loss, double (&acc)[12][12]) {
  return normal_equations_impl<false>(k, set, loss, acc);
}

SQPOSE_KERNEL_CLONES
double normal_equations_radial(const KernelParams& k, const PointSet& set, const Loss& loss,
                               double (&acc)[12][12]) {
  return normal_equations_impl<true>(k, set, loss, acc);
}

namespace {

/// sum w rho(r) over the set (cost-only pass); see block_loss.
template <bool kRadial>
[[gnu::always_inline]] inline double loss_sum_impl(const KernelParams& k, const PointSet& s, const Loss& loss) {
  alignas(64) float out[12][kBlock];
  double total = 0.0;
  for (std::size_t b = 0; b < s.n; b += kBlock) {
    const int m = static_cast<int>(std::min<std::size_t>(kBlock, s.n - b));
    if constexpr (kRadial)
      radial_kernel<false>(k, s.x + b, s.y + b, s.z + b, m, out);
    else
      kernel<false>(k, s.x + b, s.y + b, s.z + b, m, out);
    total += block_loss(out[11], s.w ? s.w + b : nullptr, m, loss, nullptr);
  }
  return total;
}

}  // namespace

SQPOSE_KERNEL_CLONES
double loss_sum(const KernelParams& k, const PointSet& s, const Loss& loss) {
  return loss_sum_impl<false>(k, s, loss);
}

SQPOSE_KERNEL_CLONES
double loss_sum_radial(const KernelParams& k, const PointSet& s, const Loss& loss) {
  return loss_sum_impl<true>(k, s, loss);
}

/// The mixture's E-step statistics over the set: sum w p r^2 and sum w p, p the posterior
/// inlier probability under `loss` (a mixture loss), for sigma^2 = their ratio.
SQPOSE_KERNEL_CLONES
void radial_posterior_moments(const KernelParams& k, const PointSet& s, const Loss& loss, double& wpr2,
                              double& wp) {
  alignas(64) float out[12][kBlock];
  wpr2 = wp = 0.0;
  const float inv = 1.0f / loss.two_s2, kappa = loss.kappa;
  for (std::size_t b = 0; b < s.n; b += kBlock) {
    const int m = static_cast<int>(std::min<std::size_t>(kBlock, s.n - b));
    radial_kernel<false>(k, s.x + b, s.y + b, s.z + b, m, out);
    const float* w = s.w ? s.w + b : nullptr;
    float a = 0.0f, c = 0.0f;
    for (int i = 0; i < m; ++i) {
      const float r2 = out[11][i] * out[11][i];
      const float g = fast_expf(-r2 * inv);
      const float p = (w ? w[i] : 1.0f) * g / (g + kappa);
      a += p * r2;
      c += p;
    }
    wpr2 += a;
    wp += c;
  }
}

}  // namespace sqpose::fit

namespace sqpose {

double algebraic_error(const Superquadric& sq, PointSpan cloud) {
  using fit::kBlock;
  const fit::KernelParams k = fit::unpack(fit::pack(sq), false);
  double total = 0.0;
  std::size_t n = 0;
  alignas(64) float bx[kBlock], by[kBlock], bz[kBlock];
  alignas(64) float out[12][kBlock];
  int m = 0;
  auto flush = [&] {
    fit::kernel<false>(k, bx, by, bz, m, out);
    for (int i = m; i < kBlock; ++i) out[11][i] = 0.0f;
    total += fit::lane_dot(out[11], out[11]);
    m = 0;
  };
  for (const Vec3f& p : cloud) {
    if (!is_finite(p)) continue;
    bx[m] = p.x();
    by[m] = p.y();
    bz[m] = p.z();
    ++n;
    if (++m == kBlock) flush();
  }
  if (m > 0) flush();
  return n ? total / static_cast<double>(n) : 0.0;
}

}  // namespace sqpose

namespace sqpose::internal {

double point_residual(const Superquadric& sq, Residual residual, double size_exponent, const Vec3f& p,
                      FitGradient* J) {
  const fit::Vector x = fit::pack(sq);
  alignas(64) float out[12][fit::kBlock] = {};
  const float px = p.x(), py = p.y(), pz = p.z();
  if (residual == Residual::algebraic) {
    const fit::KernelParams k = fit::unpack(x, true);
    if (J != nullptr) fit::kernel<true>(k, &px, &py, &pz, 1, out);
    else fit::kernel<false>(k, &px, &py, &pz, 1, out);
  } else {
    const fit::KernelParams k = fit::unpack_radial(x, residual == Residual::sized_radial ? size_exponent : 0.0);
    if (J != nullptr) fit::radial_kernel<true>(k, &px, &py, &pz, 1, out);
    else fit::radial_kernel<false>(k, &px, &py, &pz, 1, out);
  }
  if (J != nullptr)
    for (int i = 0; i < fit::kParams; ++i) (*J)[i] = out[i][0];
  return out[11][0];
}

}  // namespace sqpose::internal
