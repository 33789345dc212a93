// fit/src/alignment_pass.cpp — step (c)'s full-data pass: every static sample at the subsample's
// solution, several samples at a time.
//
// What it computes (contract: Refinement in alignment_detail.hpp). At (Q, s) and threshold τ, for
// each static sample: the dip residual rᵢ = ĝᵢᵀQm̂ᵢ − s (stored, consistent or not), whether it is
// consistent (|rᵢ| ≤ τ and the joint test with its radial residual, alignment_refine.cpp's
// header), and over the consistent ones the sums of the Newton step and of the information:
// Σrᵢ², Σrᵢ, Σuᵢrᵢ, Σuᵢ, Σuᵢuᵢᵀ (uᵢ = Qm̂ᵢ × ĝᵢ) and the θ_m gradient's Σwᵢ and sym Σwᵢmᵢᵀ.
//
// How. It works in the accelerometer frame: Q is orthogonal, so hᵢ = Qm̂ᵢ = QA(rawᵢ − b)/
// |QA(rawᵢ − b)| comes from one matrix (QA) and |mᵢ| = |QA(rawᵢ − b)|. The θ_m gradient needs Σwᵢ
// and the symmetric part of Σwᵢmᵢᵀ (alignment_joint.cpp), with wᵢ = (rᵢ/|mᵢ|)tᵢ,
// tᵢ = Qᵀĝᵢ − dᵢm̂ᵢ = Qᵀeᵢ, eᵢ = ĝᵢ − dᵢhᵢ: Σwᵢ = QᵀΣ(rᵢ/|mᵢ|)eᵢ and sym Σwᵢmᵢᵀ =
// Qᵀ·sym(Σrᵢeᵢhᵢᵀ)·Q, nine sums instead of the 21 of Σwᵢmᵢᵀ in full.
//
// Lanes. The arithmetic of one sample is the same for every sample, so the pass runs one sample
// per SIMD lane, on scalar expressions of GCC/Clang vector types: four lanes (256-bit AVX2
// registers) where the processor has them, chosen at run time, and two (SSE2, the build's
// baseline) elsewhere. Each lane computes exactly what the scalar expressions give (the same IEEE
// operations, no FMA, which would round differently), so the residuals and the selection do not
// depend on the lane count; the sums are added per lane and the lanes at the end, so they differ
// between the two encodings by rounding only. Four lanes take half the time per sample of two
// (measured with the time-stamp counter around the pass, fit_bench's 3,000 samples: ≈ 25 against
// ≈ 50 counter ticks per static sample): the loop body is ≈ 200 instructions either way, one
// sample's chain of dependent operations (norms, square roots, divisions, selection, sums) is
// long, and the processor overlaps only a few iterations, so the samples per iteration set the
// rate. The selection is made on all lanes at once (masks, no branch or lane extraction per
// sample), and the last samples that do not fill the lanes run after the loop with the spare
// lanes repeating one of them, unused, so the loop has no test for them.
#include <algorithm>
#include <cmath>
#include <memory>

#include "alignment_detail.hpp"

namespace magcal::detail {
namespace {

// One vector type of L doubles with its square root and lane bits (alignment_detail.hpp has the
// other operations). The four-lane ones are plain per-lane code, always inlined into the function
// compiled for AVX2, where the compiler makes one vsqrtpd of the four square roots
// (-fno-math-errno): a target-specific builtin would need a target attribute of its own, and GCC
// and Clang refuse to inline such a function into the template, which has none.
template <int L>
struct Lanes;

template <>
struct Lanes<2> {
  using V = Pair;
  using M = Mask;
  // √ of both lanes in one instruction where the target has it (SSE2's sqrtpd; correctly
  // rounded, so the same as two scalar square roots).
  static V sqrt(V x) {
#if defined(__SSE2__)
    return __builtin_ia32_sqrtpd(x);
#else
    return pair_sqrt(x);
#endif
  }
  static int bits(M m) { return lane_bits(m); }
};

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define MAGCAL_AVX2_PASS 1
typedef double Quad __attribute__((vector_size(32)));
using QuadMask = decltype(Quad{} < Quad{});
template <>
struct Lanes<4> {
  using V = Quad;
  using M = QuadMask;
  __attribute__((always_inline)) static V sqrt(V x) {
    return V{std::sqrt(x[0]), std::sqrt(x[1]), std::sqrt(x[2]), std::sqrt(x[3])};
  }
  __attribute__((always_inline)) static int bits(M m) {
    return int(m[0] & 1) | int(m[1] & 2) | int(m[2] & 4) | int(m[3] & 8);
  }
};
#endif

template <int L>
__attribute__((always_inline)) inline void full_data_pass_lanes(const StaticSet& set,
                                                                const Matrix3d& q, double s,
                                                                double threshold, Refinement& out) {
  using T = Lanes<L>;
  using V = typename T::V;
  using M = typename T::M;
  const Matrix3d qa = q * set.soft_iron;
  double me[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) me[3 * r + c] = qa(r, c);
  const double o0 = set.offset[0], o1 = set.offset[1], o2 = set.offset[2];
  const double f_ref = set.field_strength, inv_rmse = set.inv_rmse, sign = set.down_sign;
  V rss{}, sum_r{}, ur[3]{}, u_sum[3]{}, uu[6]{}, e_sum[3]{}, eh[6]{};
  // Plain pointers, not the set's vectors and spans: the stores through `residual` and `rejected`
  // could alias their data pointers, which the compiler would then reload after each sample.
  const std::size_t n = set.size();
  const std::size_t* index = set.index.get();
  const Vec3* magnetometer = set.magnetometer.data();
  const Vec3* accelerometer = set.accelerometer.data();
  double* residual = out.residual.data();
  // The rejected samples' indices are written branch-free: every sample's, the count advanced past
  // the rejected ones only.
  const std::unique_ptr<std::size_t[]> rejected(new std::size_t[n]);
  std::size_t n_rejected = 0;
  V one, zero{};
  for (int l = 0; l < L; ++l) one[l] = 1.0;
  // The samples idx[0..L) in the lanes, `lanes` those that hold a sample (the others repeat one):
  // stores their residuals, adds the used ones to the sums, returns which lanes are used (bit l:
  // lane l).
  const auto add = [&](const std::size_t* idx, M lanes) __attribute__((always_inline)) {
    V x0, x1, x2, a0, a1, a2;
    for (int l = 0; l < L; ++l) {
      const Vec3 &raw = magnetometer[idx[l]], &acc = accelerometer[idx[l]];
      x0[l] = raw[0], x1[l] = raw[1], x2[l] = raw[2];
      a0[l] = acc[0], a1[l] = acc[1], a2[l] = acc[2];
    }
    x0 -= o0, x1 -= o1, x2 -= o2;
    const V m0 = me[0] * x0 + me[1] * x1 + me[2] * x2;  // Q·A(raw − b)
    const V m1 = me[3] * x0 + me[4] * x1 + me[5] * x2;
    const V m2 = me[6] * x0 + me[7] * x1 + me[8] * x2;
    const V m_norm = T::sqrt(m0 * m0 + m1 * m1 + m2 * m2);
    const V a_norm = T::sqrt(a0 * a0 + a1 * a1 + a2 * a2);
    // A lane whose field or acceleration is zero has no direction: it is not used.
    const M ok = both(m_norm > zero, a_norm > zero);
    const V im = one / blend(ok, m_norm, one);
    const V ig = sign / blend(ok, a_norm, one);
    const V h0 = m0 * im, h1 = m1 * im, h2 = m2 * im;  // Q m̂
    const V g0 = a0 * ig, g1 = a1 * ig, g2 = a2 * ig;  // ĝ
    const V d = g0 * h0 + g1 * h1 + g2 * h2;
    const V r = d - s;
    for (int l = L - 1; l >= 0; --l) residual[idx[l]] = r[l];
    const V z = (m_norm - f_ref) * inv_rmse;
    const M use = both(both(lanes, ok), consistent(r, z, threshold));
    const V w = V(use & M(one));  // 1 or 0
    const V rw = r * w;           // the residual of a used lane, 0 otherwise
    rss += rw * r;
    sum_r += rw;
    const V u0 = h1 * g2 - h2 * g1, u1 = h2 * g0 - h0 * g2, u2 = h0 * g1 - h1 * g0;
    const V wu0 = w * u0, wu1 = w * u1, wu2 = w * u2;  // u = Q m̂ × ĝ of a used lane
    ur[0] += wu0 * r;
    ur[1] += wu1 * r;
    ur[2] += wu2 * r;
    u_sum[0] += wu0;
    u_sum[1] += wu1;
    u_sum[2] += wu2;
    uu[0] += wu0 * u0, uu[1] += wu1 * u0, uu[2] += wu2 * u0;
    uu[3] += wu1 * u1, uu[4] += wu2 * u1, uu[5] += wu2 * u2;
    const V e0 = g0 - d * h0, e1 = g1 - d * h1, e2 = g2 - d * h2;
    const V pn = rw * im, v0 = rw * e0, v1 = rw * e1, v2 = rw * e2;
    e_sum[0] += pn * e0;
    e_sum[1] += pn * e1;
    e_sum[2] += pn * e2;
    eh[0] += v0 * h0, eh[1] += v1 * h1, eh[2] += v2 * h2;
    eh[3] += v0 * h1 + v1 * h0, eh[4] += v0 * h2 + v2 * h0, eh[5] += v1 * h2 + v2 * h1;
    return T::bits(use);
  };
  M all_lanes;
  for (int l = 0; l < L; ++l) all_lanes[l] = -1;
  std::size_t k = 0;
  for (; k + L <= n; k += L) {
    const int bits = add(index + k, all_lanes);
    for (int l = 0; l < L; ++l) {
      rejected[n_rejected] = index[k + l];
      n_rejected += (~bits >> l) & 1;
    }
  }
  if (k < n) {  // the last n − k < L samples; the spare lanes repeat the last one, unused
    std::size_t idx[L];
    M lanes;
    for (int l = 0; l < L; ++l) {
      idx[l] = index[std::min(k + std::size_t(l), n - 1)];
      lanes[l] = k + std::size_t(l) < n ? -1 : 0;
    }
    const int bits = add(idx, lanes);
    for (std::size_t l = 0; k + l < n; ++l) {
      rejected[n_rejected] = idx[l];
      n_rejected += (~bits >> l) & 1;
    }
  }
  out.rejected.assign(rejected.get(), rejected.get() + n_rejected);
  const auto sum = [](const V& p) __attribute__((always_inline)) {
    double total = 0.0;
    for (int l = 0; l < L; ++l) total += p[l];
    return total;
  };
  out.n_used = double(n - n_rejected);
  out.rss = sum(rss);
  out.sum_r = sum(sum_r);
  out.sum_ur = Vector3d(sum(ur[0]), sum(ur[1]), sum(ur[2]));
  Eigen::Matrix4d& h = out.align_information;
  h << sum(uu[0]), sum(uu[1]), sum(uu[2]), -sum(u_sum[0]), sum(uu[1]), sum(uu[3]), sum(uu[4]),
      -sum(u_sum[1]), sum(uu[2]), sum(uu[4]), sum(uu[5]), -sum(u_sum[2]), -sum(u_sum[0]),
      -sum(u_sum[1]), -sum(u_sum[2]), out.n_used;
  Matrix3d sym;  // sym(Σ rᵢeᵢhᵢᵀ)
  sym << sum(eh[0]), sum(eh[3]) / 2, sum(eh[4]) / 2, sum(eh[3]) / 2, sum(eh[1]), sum(eh[5]) / 2,
      sum(eh[4]) / 2, sum(eh[5]) / 2, sum(eh[2]);
  out.sum_w = q.transpose() * Vector3d(sum(e_sum[0]), sum(e_sum[1]), sum(e_sum[2]));
  out.sum_wm_sym = q.transpose() * sym * q;
}

#if defined(MAGCAL_AVX2_PASS)
__attribute__((target("avx2"))) void full_data_pass_avx2(const StaticSet& set, const Matrix3d& q,
                                                         double s, double threshold,
                                                         Refinement& out) {
  full_data_pass_lanes<4>(set, q, s, threshold, out);
}
#endif

}  // namespace

void full_data_pass(const StaticSet& set, const Matrix3d& q, double s, double threshold,
                    Refinement& out, PassLanes lanes) {
#if defined(MAGCAL_AVX2_PASS)
  // __builtin_cpu_init first: the answer must hold even before static constructors have run.
  static const bool avx2 = (__builtin_cpu_init(), __builtin_cpu_supports("avx2"));
  if (avx2 && lanes == PassLanes::widest) return full_data_pass_avx2(set, q, s, threshold, out);
#endif
  (void)lanes;
  full_data_pass_lanes<2>(set, q, s, threshold, out);
}

}  // namespace magcal::detail
