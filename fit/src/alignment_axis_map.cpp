// fit/src/alignment_axis_map.cpp — step (b): the right-angle part of the mag→accel matrix.
//
// Candidates: the 48 signed permutations P (accel_j = ±mag_{π(j)}), 24 proper (det +1) and 24
// with a reflection (det −1). The right one makes the dip most constant: dᵢ = ĝᵢ·(P m̂ᵢ) scatters
// only by the noise and the few degrees of mounting error, while a map that is wrong by 90° or
// 180° about some axis scatters it by tens of degrees (unless the attitudes never exercise that
// axis — the unobservable case, which shows as a tie).
//
// 1. P and −P give the same scatter with opposite mean (the dot products change sign), so the 24
//    pairs are ranked by the scatter of dᵢ computed from the subsample's moments (O(1) each, see
//    alignment_detail.hpp): var = (vᵀ Σxxᵀ v − (Σx·v)²/n)/n with v = vec(P).
// 2. The best kCandidates pairs (least-squares scatter, which disturbed samples inflate for every
//    map alike) are compared by a robust scatter, 1.4826·median|dᵢ − median d|; the least wins.
//    map_contrast = runner-up's robust scatter / winner's: ≈ 1 when two maps tie.
// 3. Within the winning pair: the client's handedness when given (det P = +1 right, −1 left);
//    otherwise the sign of the dip, median dᵢ, that the hemisphere implies (north: dip > 0).
//    Within kMinDipForSignDeg of the magnetic equator that sign is not trustworthy, and without a
//    stated handedness the pair stays ambiguous.
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "alignment_detail.hpp"

namespace magcal::detail {
namespace {

// Pairs compared robustly: the true map's least-squares scatter is the smallest unless
// disturbances swamp it, and even then it stays among the few smallest (a 90° error adds
// a scatter of ≈ sin²(angle between the axes and gravity) ≈ 0.1–0.5, disturbances of 15 % of the
// samples at ≈ 10° add ≈ 0.005 to every map alike).
constexpr int kCandidates = 4;
// The robust scatters use every second subsample sample (≥ 250 when the subsample is full: a
// median absolute deviation right to ≈ 7 %, against contrasts of 2 or more that it decides).
constexpr std::size_t kScatterStride = 2;
// Dip sign needed to choose between S and −S without a stated handedness: 3°, three times the
// ≈ 1° bias an uncalibrated accelerometer's scale errors leave on the dip (its 1σ from noise is
// far smaller). Only within ≈ ±3° of the magnetic equator does the rule not apply.
constexpr double kMinDipForSignDeg = 3.0;
constexpr double kDeg = std::numbers::pi / 180.0;

struct SignedPermutation {
  std::array<int, 3> column;  // accel axis j = sign[j] · mag axis column[j]
  std::array<double, 3> sign;
  Matrix3d matrix() const {
    Matrix3d m = Matrix3d::Zero();
    for (int j = 0; j < 3; ++j) m(j, column[j]) = sign[j];
    return m;
  }
};

// The 24 pair representatives (sign of accel x = +1); the other 24 maps are their negatives.
std::vector<SignedPermutation> pair_representatives() {
  std::vector<SignedPermutation> out;
  std::array<int, 3> perm{0, 1, 2};
  do {
    for (int bits = 0; bits < 4; ++bits)
      out.push_back({perm, {1.0, (bits & 1) ? -1.0 : 1.0, (bits & 2) ? -1.0 : 1.0}});
  } while (std::next_permutation(perm.begin(), perm.end()));
  return out;
}

double median_in_place(std::vector<double>& v) {
  auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

struct Scatter {
  double robust = 0.0;  // 1.4826·MAD of dᵢ
  double median = 0.0;  // median dᵢ
};

Scatter robust_scatter(const std::vector<UnitPair>& pairs, const SignedPermutation& p,
                       std::vector<double>& scratch) {
  // Every kScatterStride-th sample: the decision is between scatters that differ severalfold.
  scratch.resize((pairs.size() + kScatterStride - 1) / kScatterStride);
  for (std::size_t k = 0; k < scratch.size(); ++k) {
    const Vector3d& g = pairs[k * kScatterStride].down;
    const Vector3d& m = pairs[k * kScatterStride].field;
    scratch[k] = p.sign[0] * g[0] * m[p.column[0]] + p.sign[1] * g[1] * m[p.column[1]] +
                 p.sign[2] * g[2] * m[p.column[2]];
  }
  Scatter s;
  s.median = median_in_place(scratch);
  for (double& d : scratch) d = std::fabs(d - s.median);
  s.robust = 1.4826 * median_in_place(scratch);
  return s;
}

}  // namespace

AxisMapChoice choose_axis_map(const StaticSet& set, const Moments& moments,
                              const AlignmentOptions& options) {
  assert(!set.sub_pairs.empty());

  const std::vector<SignedPermutation> pairs = pair_representatives();
  std::vector<std::pair<double, int>> ranked;
  for (int k = 0; k < int(pairs.size()); ++k)
    ranked.push_back({moments.centred_cost(vec(pairs[k].matrix())), k});
  std::partial_sort(ranked.begin(), ranked.begin() + kCandidates, ranked.end());

  std::vector<double> scratch;
  std::array<Scatter, kCandidates> scatter;
  int best = 0;
  for (int c = 0; c < kCandidates; ++c) {
    scatter[c] = robust_scatter(set.sub_pairs, pairs[ranked[c].second], scratch);
    if (scatter[c].robust < scatter[best].robust) best = c;
  }
  double runner_up = std::numeric_limits<double>::infinity();
  for (int c = 0; c < kCandidates; ++c)
    if (c != best) runner_up = std::min(runner_up, scatter[c].robust);

  AxisMapChoice choice;
  const Matrix3d representative = pairs[ranked[best].second].matrix();
  choice.contrast = runner_up / std::max(scatter[best].robust, 1e-300);
  bool flip = false;
  if (options.handedness) {
    const bool left = representative.determinant() < 0.0;
    flip = left != (*options.handedness == Handedness::left);
    choice.sign_from_handedness = true;
  } else {
    flip = (scatter[best].median >= 0.0) != (options.hemisphere == Hemisphere::north);
  }
  const Matrix3d p = flip ? Matrix3d(-representative) : representative;
  const double dot = flip ? -scatter[best].median : scatter[best].median;
  const double dip = std::asin(std::clamp(dot, -1.0, 1.0)) / kDeg;
  char buf[240];
  if (options.handedness) {
    std::snprintf(buf, sizeof buf,
                  "axis map sign from the stated handedness (%s): dip %.1f°, magnetic %s "
                  "hemisphere",
                  std::string(to_string(*options.handedness)).c_str(), dip,
                  dip >= 0 ? "northern" : "southern");
  } else {
    choice.sign_ambiguous = std::fabs(dip) < kMinDipForSignDeg;
    std::snprintf(buf, sizeof buf,
                  "axis map sign chosen for a dip %s 0 (magnetic %s hemisphere%s); its mirror "
                  "image with the opposite dip and handedness fits equally: state the handedness "
                  "if that is wrong",
                  dot >= 0 ? ">" : "<",
                  options.hemisphere == Hemisphere::north ? "northern" : "southern",
                  options.hemisphere == Hemisphere::north ? ", the default" : "");
  }
  choice.note = buf;
  choice.map = p;
  return choice;
}

std::string axis_map_words(const Matrix3d& map) {
  static constexpr char kAxis[3] = {'x', 'y', 'z'};
  std::string out;
  for (int j = 0; j < 3; ++j) {
    int column = 0;
    for (int k = 1; k < 3; ++k)
      if (std::fabs(map(j, k)) > std::fabs(map(j, column))) column = k;
    if (j) out += ',';
    out += map(j, column) < 0 ? '-' : '+';
    out += kAxis[column];
  }
  return out;
}

}  // namespace magcal::detail
