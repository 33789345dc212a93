// fit/src/alignment_moments.cpp — the moment sums and rotation helpers the alignment steps share
// (see alignment_detail.hpp for why the problem reduces to moments).
#include <algorithm>
#include <cmath>

#include "alignment_detail.hpp"

namespace magcal::detail {

std::vector<std::size_t> stratified(std::size_t n, std::size_t cap) {
  const std::size_t m = std::min(n, cap);
  std::vector<std::size_t> out(m);
  for (std::size_t k = 0; k < m; ++k) out[k] = k * n / m;  // k < cap: no overflow
  return out;
}

Moments moments_of(const std::vector<UnitPair>& pairs) {
  LowerSums<9> sums;
  for (const UnitPair& p : pairs) sums.add(kron(p.down, p.field).data());
  sums.flush();
  Moments m;
  m.lower = sums.outer();  // full, so also its lower triangle
  m.x = sums.sum();
  m.n = sums.count();
  return m;
}

double Moments::centred_cost(const Vector9d& v) const {
  if (!(n > 0)) return 0.0;
  const double sum = x.dot(v);
  return std::max(0.0, v.dot(full() * v) - sum * sum / n);
}

double Moments::angle_cost(const Vector9d& v) const {
  const double m = mean(v);
  return centred_cost(v) / std::max(1.0 - m * m, kMinCos2);
}

Matrix9d Moments::full() const {
  Matrix9d m = lower;
  for (int c = 0; c < 9; ++c)
    for (int r = 0; r < c; ++r) m(r, c) = m(c, r);
  return m;
}

Eigen::Matrix<double, 9, 3> rotation_jacobian(const Matrix3d& q) {
  Eigen::Matrix<double, 9, 3> b;
  for (int a = 0; a < 3; ++a) {
    Matrix3d skew = Matrix3d::Zero();
    const Vector3d e = Vector3d::Unit(a);
    skew << 0, -e[2], e[1], e[2], 0, -e[0], -e[1], e[0], 0;
    b.col(a) = vec(skew * q);
  }
  return b;
}

Matrix3d rotation_exp(const Vector3d& omega) {
  const double angle = omega.norm();
  if (angle == 0.0) return Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
}

Vector3d rotation_log(const Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.angle() * aa.axis();
}

}  // namespace magcal::detail
