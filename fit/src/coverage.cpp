// Coverage map geometry: 100 equal-area cells in 9 rings of constant z (layout in magcal/fit.hpp).
//
// Equal area follows from Archimedes: the area of a sphere zone between z₁ and z₂ is 2π(z₂ − z₁),
// proportional to its height. A ring of n cells of area 4π/100 therefore spans a height of
// 2n/100 in z, so ring boundaries are z = 1 − 2C/100 with C the number of cells above.
#include <array>
#include <cmath>
#include <numbers>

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

int coverage_cell_index(const Vec3& direction) {
  const double norm = std::sqrt(direction[0] * direction[0] + direction[1] * direction[1] +
                                direction[2] * direction[2]);
  if (!(norm > 0.0) || !std::isfinite(norm)) return -1;
  const double z = direction[2] / norm;
  std::size_t ring = 0;
  while (ring + 1 < kRingCells.size() && z < ring_top_z(ring + 1)) ++ring;
  double phi = std::atan2(direction[1], direction[0]);
  if (phi < 0.0) phi += 2.0 * std::numbers::pi;
  int sector = static_cast<int>(phi / (2.0 * std::numbers::pi) * kRingCells[ring]);
  if (sector >= kRingCells[ring]) sector = kRingCells[ring] - 1;  // φ rounding to exactly 2π
  return cells_above(ring) + sector;
}

}  // namespace magcal
