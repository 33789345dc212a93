// mat3.hpp — the few 3×3 operations the exporters need, on magcal's row-major std::array types.
// Eigen would be overkill for a dozen multiplications and must stay out of this library's headers.
#pragma once

#include <algorithm>
#include <cmath>

#include "magcal/fit.hpp"

namespace magcal::exporting {

inline Mat3 identity3() { return Mat3{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}; }

inline Mat3 multiply(const Mat3& a, const Mat3& b) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) out[r][c] += a[r][k] * b[k][c];
  return out;
}

inline Vec3 multiply(const Mat3& a, const Vec3& v) {
  Vec3 out{};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) out[r] += a[r][k] * v[k];
  return out;
}

inline Mat3 transpose(const Mat3& a) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[c][r] = a[r][c];
  return out;
}

inline Vec3 scaled(const Vec3& v, double s) { return {v[0] * s, v[1] * s, v[2] * s}; }

inline double determinant(const Mat3& m) {
  return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
         m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

// Largest |a − b| over the nine entries.
inline double max_abs_difference(const Mat3& a, const Mat3& b) {
  double worst = 0.0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(a[r][c] - b[r][c]));
  return worst;
}

// Rotation angle of a proper rotation matrix, degrees (0 … 180); clamps rounding outside [−1, 1].
inline double rotation_angle_deg(const Mat3& r) {
  const double cosine = std::clamp((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(cosine) * 180.0 / 3.14159265358979323846;
}

}  // namespace magcal::exporting
