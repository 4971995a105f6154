// SPDX-License-Identifier: BSD-3-Clause
// The silhouette residuals (silhouette_term.hpp).
#include "silhouette_term.hpp"

#include <cmath>

#include "internal.hpp"
#include "sqpose/core/math/fast_math.hpp"

namespace sqpose::fit {
namespace {

/// log |cos|, log |sin| and the signs of the sample angles (eta, omega) of the surface's
/// explicit form (Superquadric::surface_point): computed once.
struct SilAngles {
  double lce[kSilSamples], lse[kSilSamples], lco[kSilSamples], lso[kSilSamples];
  double sce[kSilSamples], sse[kSilSamples], sco[kSilSamples], sso[kSilSamples];
};

const SilAngles& sil_angles() {
  static const SilAngles table = [] {
    SilAngles t{};
    constexpr double kPi = 3.141592653589793;
    for (int i = 0; i < kSilEta; ++i)
      for (int j = 0; j < kSilOmega; ++j) {
        const int k = i * kSilOmega + j;
        const double eta = -kPi / 2 + kPi * (i + 0.5) / kSilEta, om = -kPi + 2 * kPi * (j + 0.5) / kSilOmega;
        t.lce[k] = std::log(std::abs(std::cos(eta)));
        t.lse[k] = std::log(std::abs(std::sin(eta)));
        t.lco[k] = std::log(std::abs(std::cos(om)));
        t.lso[k] = std::log(std::abs(std::sin(om)));
        t.sce[k] = std::cos(eta) < 0 ? -1.0 : 1.0;
        t.sse[k] = std::sin(eta) < 0 ? -1.0 : 1.0;
        t.sco[k] = std::cos(om) < 0 ? -1.0 : 1.0;
        t.sso[k] = std::sin(om) < 0 ? -1.0 : 1.0;
      }
    return t;
  }();
  return table;
}

/// silhouette_accumulate() with jtj, jtr and cost, or (all nullptr) silhouette_sum().
double accumulate(const Vector& x, const SilhouetteTerm& term, Matrix* jtj, Vector* jtr, double* cost) {
  const SilAngles& A = sil_angles();
  const Mat3d R = rotation_of(x);
  const Vec3d a = x.segment<3>(kA), t = x.segment<3>(kT);
  const double e1 = x[kE1], e2 = x[kE2];
  // The signed powers of the samples' cosines and sines: those of eta depend on the row
  // i only, those of omega on the column j only (k = i kSilOmega + j).
  double C[kSilEta], S[kSilEta], Cw[kSilOmega], Sw[kSilOmega];
  for (int i = 0; i < kSilEta; ++i) {
    const int k = i * kSilOmega;
    C[i] = A.sce[k] * fastmath::fast_exp(e1 * A.lce[k]);
    S[i] = A.sse[k] * fastmath::fast_exp(e1 * A.lse[k]);
  }
  for (int j = 0; j < kSilOmega; ++j) {
    Cw[j] = A.sco[j] * fastmath::fast_exp(e2 * A.lco[j]);
    Sw[j] = A.sso[j] * fastmath::fast_exp(e2 * A.lso[j]);
  }
  // The samples' directions, then their distances in one call (a loop that vectorises),
  // then the Jacobians of the samples outside the silhouette.
  double qx[kSilSamples], qy[kSilSamples], qz[kSilSamples], cx[kSilSamples], cy[kSilSamples], cz[kSilSamples],
      izs[kSilSamples];
  double us[kSilSamples], vs[kSilSamples], Ds[kSilSamples], dus[kSilSamples], dvs[kSilSamples];
  bool seen[kSilSamples];
  for (int k = 0; k < kSilSamples; ++k) {
    const int i = k / kSilOmega, j = k % kSilOmega;
    const Vec3d q(a.x() * C[i] * Cw[j], a.y() * C[i] * Sw[j], a.z() * S[i]);
    const Vec3d sp = R * q + t;
    const Vec3d sc = term.offset + term.scale * sp;
    seen[k] = sc.z() > 1e-9;
    const double iz = seen[k] ? 1.0 / sc.z() : 0.0;
    qx[k] = q.x();
    qy[k] = q.y();
    qz[k] = q.z();
    cx[k] = sc.x();
    cy[k] = sc.y();
    cz[k] = sc.z();
    izs[k] = iz;
    us[k] = seen[k] ? sc.x() * iz : 0.0;
    vs[k] = seen[k] ? sc.y() * iz : 0.0;
  }
  term.field->distances(us, vs, kSilSamples, Ds, dus, dvs);
  double plain = 0.0;
  Matrix h = Matrix::Zero();  // the samples' J^T J, upper triangle
  const bool front = term.front_margin >= 0.0;
  for (int k = 0; k < kSilSamples; ++k) {
    if (!seen[k]) continue;
    const double D = Ds[k];
    double Dn = 0.0;
    Vec3d g;  // dr/ds' = lambda dD/ds (the scales cancel)
    if (D > 0.0) {  // outside the silhouette: the distance to it
      Dn = D / term.scale;
      if (jtj != nullptr) {
        const double du = dus[k], dv = dvs[k], iz = izs[k];
        g = term.lambda * Vec3d(du * iz, dv * iz, -(du * cx[k] + dv * cy[k]) * iz * iz);
      }
    } else if (front) {  // inside: not nearer than the surface the camera saw there
      const double near = term.field->nearest_depth(us[k], vs[k]);  // +inf: no point near
      const double excess = near - term.front_margin - cz[k];
      if (!(near < kInf) || !(excess > 0.0)) continue;
      Dn = excess / term.scale;
      g = Vec3d(0.0, 0.0, -term.lambda);
    } else {
      continue;
    }
    plain += Dn * Dn;
    if (jtj == nullptr) continue;
    const double r = term.lambda * Dn;
    const Vec3d q(qx[k], qy[k], qz[k]);
    const Vec3d Rg = R.transpose() * g;
    FitGradient J;
    for (int d = 0; d < 3; ++d) J[kA + d] = Rg[d] * q[d] / a[d];
    J[kE1] = Rg.dot(Vec3d(q.x() * A.lce[k], q.y() * A.lce[k], q.z() * A.lse[k]));
    J[kE2] = Rg.dot(Vec3d(q.x() * A.lco[k], q.y() * A.lso[k], 0.0));
    J.segment<3>(kRot) = q.cross(Rg);
    J.segment<3>(kT) = g;
    for (int c = 0; c < kParams; ++c)  // h += J J^T, the upper triangle (column c, rows <= c)
      for (int r2 = 0; r2 <= c; ++r2) h(r2, c) += J[r2] * J[c];
    *jtr += r * J;
    *cost += 0.5 * r * r;
  }
  if (jtj != nullptr) *jtj += h.selfadjointView<Eigen::Upper>();
  return plain;
}

}  // namespace

double silhouette_accumulate(const Vector& x, const SilhouetteTerm& term, Matrix& jtj, Vector& jtr, double& cost) {
  return accumulate(x, term, &jtj, &jtr, &cost);
}

double silhouette_sum(const Vector& x, const SilhouetteTerm& term) {
  return accumulate(x, term, nullptr, nullptr, nullptr);
}

}  // namespace sqpose::fit

namespace sqpose::internal {

double silhouette_cost(const Superquadric& sq, const SilhouetteField& field, const Vec3d& offset, double scale,
                       double lambda, double front_margin, FitGradient* gradient) {
  const fit::SilhouetteTerm term{&field, offset, scale, lambda, front_margin};
  fit::Matrix jtj = fit::Matrix::Zero();
  fit::Vector jtr = fit::Vector::Zero();
  double cost = 0.0;
  fit::silhouette_accumulate(fit::pack(sq), term, jtj, jtr, cost);
  if (gradient != nullptr) *gradient = jtr;
  return cost;
}

}  // namespace sqpose::internal
