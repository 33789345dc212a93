// coverage.cpp — step 8 of fit() (see fit.cpp's essay) and the coverage map's geometry: 100
// equal-area cells in 9 rings of constant z (layout in magcal/fit.hpp).
//
// Equal area follows from Archimedes: the area of a sphere zone between z₁ and z₂ is 2π(z₂ − z₁),
// proportional to its height. A ring of n cells of area 4π/100 therefore spans a height of
// 2n/100 in z, so ring boundaries are z = 1 − 2C/100 with C the number of cells above.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <vector>

#include "engine.hpp"
#include "magcal/fit.hpp"

namespace magcal {
namespace {

// Cells per ring, north (+z) to south. Sum = kCoverageCellCount; symmetric about the equator;
// each count ≈ 2π·sin(θ_centre)/0.3545 (0.3545 rad = side of a square cell of area 4π/100).
constexpr std::array<int, 9> kRingCells{3, 9, 14, 16, 16, 16, 14, 9, 3};

constexpr int cells_above(std::size_t ring) {
  int c = 0;
  for (std::size_t r = 0; r < ring; ++r) c += kRingCells[r];
  return c;
}
static_assert(cells_above(kRingCells.size()) == kCoverageCellCount);

double ring_top_z(std::size_t ring) { return 1.0 - 2.0 * cells_above(ring) / kCoverageCellCount; }

}  // namespace

std::vector<Vec3> coverage_cell_centres() {
  std::vector<Vec3> centres;
  centres.reserve(kCoverageCellCount);
  for (std::size_t ring = 0; ring < kRingCells.size(); ++ring) {
    const double z = 0.5 * (ring_top_z(ring) + ring_top_z(ring + 1));
    const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
    for (int k = 0; k < kRingCells[ring]; ++k) {
      const double phi = 2.0 * std::numbers::pi * (k + 0.5) / kRingCells[ring];
      centres.push_back({rho * std::cos(phi), rho * std::sin(phi), z});
    }
  }
  return centres;
}

namespace {

// Boundary directions (cos, sin of 2πk/n, k = 0..n) of every ring's sectors.
struct SectorBoundaries {
  std::array<std::vector<std::array<double, 2>>, kRingCells.size()> ring;
  SectorBoundaries() {
    for (std::size_t r = 0; r < kRingCells.size(); ++r)
      for (int k = 0; k <= kRingCells[r]; ++k) {
        const double phi = 2.0 * std::numbers::pi * k / kRingCells[r];
        ring[r].push_back({std::cos(phi), std::sin(phi)});
      }
  }
};
const SectorBoundaries kBoundaries;

// atan2(y, x) in [0, 2π) to within 0.005 rad (octant reduction and a two-term atan): only a
// first guess of the sector, which sector_of() then settles exactly. libm's atan2 was a fifth of
// a whole fit's time at large N. Branch-free: the octant of a random direction is unpredictable,
// and three mispredicted branches cost more than the arithmetic.
double rough_angle(double x, double y) {
  constexpr double kPi = std::numbers::pi;
  const double ax = std::fabs(x), ay = std::fabs(y);
  const double a = std::min(ax, ay) / std::max(ax, ay);
  double phi = a * (0.25 * kPi + 0.273 * (1.0 - a));  // atan(a), a ∈ [0, 1]
  phi += double(ay > ax) * (0.5 * kPi - 2.0 * phi);   // reflect about π/4
  phi += double(x < 0.0) * (kPi - 2.0 * phi);         // about π/2
  phi += double(y < 0.0) * (2.0 * kPi - 2.0 * phi);   // about π
  return phi;
}

// Sector k of n holds the directions from boundary k (inclusive) to boundary k + 1 (exclusive),
// counter-clockwise; a sector is narrower than π (n ≥ 3), so "counter-clockwise of" is the sign
// of a 2-D cross product. The guess is off by at most one sector; corrected without branches.
int sector_of(std::size_t ring, double x, double y) {
  const auto& b = kBoundaries.ring[ring];
  const int n = kRingCells[ring];
  int k = static_cast<int>(rough_angle(x, y) * (n / (2.0 * std::numbers::pi)));
  k = std::clamp(k, 0, n - 1);
  const auto ccw_of = [&](int j) { return int(b[j][0] * y - b[j][1] * x >= 0.0); };
  k += ccw_of(k + 1) - (1 - ccw_of(k));  // one sector short: +1; one too far: −1
  k += n & -int(k < 0);
  k -= n & -int(k >= n);
  return k;
}

// Ring of the cells whose running number (cells_above) is j = ⌊50·(1 − z)⌋: ring r spans
// z ∈ (1 − 2·C_{r+1}/100, 1 − 2·C_r/100], i.e. C_r ≤ 50·(1 − z) < C_{r+1}.
constexpr std::array<std::uint8_t, kCoverageCellCount> ring_of_cell() {
  std::array<std::uint8_t, kCoverageCellCount> ring{};
  std::size_t r = 0;
  for (int j = 0; j < kCoverageCellCount; ++j) {
    while (j >= cells_above(r + 1)) ++r;
    ring[j] = static_cast<std::uint8_t>(r);
  }
  return ring;
}

constexpr std::array<int, kRingCells.size()> first_cells() {
  std::array<int, kRingCells.size()> first{};
  for (std::size_t r = 0; r < first.size(); ++r) first[r] = cells_above(r);
  return first;
}

inline int cell_of(const Vec3& direction) {
  static constexpr auto kRingOf = ring_of_cell();
  static constexpr auto kFirstCell = first_cells();
  const double norm = std::sqrt(direction[0] * direction[0] + direction[1] * direction[1] +
                                direction[2] * direction[2]);
  if (!(norm > 0.0) || !std::isfinite(norm)) return -1;
  const double band = 0.5 * kCoverageCellCount * (1.0 - direction[2] / norm);  // ∈ [0, 100]
  const int j = std::clamp(static_cast<int>(band), 0, kCoverageCellCount - 1);
  const std::size_t ring = kRingOf[j];
  if (direction[0] == 0.0 && direction[1] == 0.0) return kFirstCell[ring];  // a pole: φ = 0
  return kFirstCell[ring] + sector_of(ring, direction[0], direction[1]);
}

}  // namespace

int coverage_cell_index(const Vec3& direction) { return cell_of(direction); }

void coverage_cell_indices(std::span<const Vec3> directions, std::span<int> cells) {
  const std::size_t n = std::min(directions.size(), cells.size());
  for (std::size_t i = 0; i < n; ++i) cells[i] = cell_of(directions[i]);
}

namespace detail {

Coverage compute_coverage(const Prepared& prep, const ModelFit& f) {
  Coverage cov;
  cov.cell_count = kCoverageCellCount;
  cov.cell_counts.assign(kCoverageCellCount, 0);
  // Calibrated direction of raw x: M(y − b) with y = (x − c)/s, i.e. (M/s)(x − x₀), x₀ = c + s·b.
  const Matrix3d a = f.m * prep.inv_scale;
  const Vector3d x0 = prep.centre + prep.scale * f.b;
  double sxx = 0, syy = 0, szz = 0, sxy = 0, sxz = 0, syz = 0;  // Σ dir·dirᵀ
  // Directions are binned a block at a time (coverage_cell_indices: one tight loop).
  constexpr std::size_t kBlock = 256;
  std::array<Vec3, kBlock> block;
  std::array<int, kBlock> cells;
  std::size_t filled_in_block = 0;
  const auto bin_block = [&] {
    coverage_cell_indices(std::span<const Vec3>(block.data(), filled_in_block),
                          std::span<int>(cells.data(), filled_in_block));
    for (std::size_t k = 0; k < filled_in_block; ++k)
      if (cells[k] >= 0) ++cov.cell_counts[cells[k]];
    filled_in_block = 0;
  };
  std::size_t next = 0, n = 0;
  for (std::size_t i = 0; i < prep.raw.size(); ++i) {
    if (next < f.outliers.size() && f.outliers[next] == i) {
      ++next;
      continue;
    }
    const Vec3& x = prep.raw[i];
    const double d0 = x[0] - x0[0], d1 = x[1] - x0[1], d2 = x[2] - x0[2];
    const Vec3 u = {a(0, 0) * d0 + a(0, 1) * d1 + a(0, 2) * d2,
                    a(1, 0) * d0 + a(1, 1) * d1 + a(1, 2) * d2,
                    a(2, 0) * d0 + a(2, 1) * d1 + a(2, 2) * d2};
    const double len2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    if (!(len2 > 0.0)) continue;
    const double inv = 1.0 / len2;
    sxx += u[0] * u[0] * inv;
    syy += u[1] * u[1] * inv;
    szz += u[2] * u[2] * inv;
    sxy += u[0] * u[1] * inv;
    sxz += u[0] * u[2] * inv;
    syz += u[1] * u[2] * inv;
    ++n;
    block[filled_in_block++] = u;
    if (filled_in_block == kBlock) bin_block();
  }
  bin_block();
  Matrix3d scatter;
  scatter << sxx, sxy, sxz, sxy, syy, syz, sxz, syz, szz;
  int filled = 0;
  for (int k = 0; k < kCoverageCellCount; ++k) {
    if (cov.cell_counts[k] > 0)
      ++filled;
    else
      cov.empty_cells.push_back(k);
  }
  cov.fraction = double(filled) / kCoverageCellCount;
  if (n > 0) {
    Eigen::SelfAdjointEigenSolver<Matrix3d> eig(scatter / double(n));
    const Vector3d ev = eig.eigenvalues();
    cov.direction_eigenvalues = {ev[2], ev[1], ev[0]};
  }
  return cov;
}

}  // namespace detail
}  // namespace magcal
