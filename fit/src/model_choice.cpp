// model_choice.cpp — step 7 of fit() (see fit.cpp's essay): which model the samples support.
//
// The candidates are offset ⊂ diagonal ⊂ full (up to the requested model; all three for `auto`),
// fitted richest first so the richest hands its robust weights and, when identified, its solution
// to the simpler ones (Handover). Each candidate ends in one explicit state:
//   not fitted  — the identified full fit's Wald statistic already puts it more than
//                 kWaldSkipMargin of BIC behind (real soft iron), so fitting it would change
//                 nothing;
//   fitted      — with the reason it is not identified, or none (identified).
// Models with no more samples than parameters are not candidates at all. Then:
//   * an explicit request the samples identify is the answer (no simpler model is fitted);
//   * otherwise, among identified candidates, a richer one replaces a simpler one only when its
//     BIC is lower by more than kBicMargin;
//   * no identified candidate: the offset-only fit is shown (and the verdict will refuse it);
//   * adequacy: when a richer, unidentified fit is much better (BIC and an rms misfit above
//     kMaxMisfitFraction of F), the chosen model is biased by soft iron the trajectory cannot pin
//     down — flagged so the verdict refuses it as insufficient_coverage rather than accept it
//     wrong.
#include <algorithm>
#include <cassert>
#include <cmath>

#include "acceptance.hpp"
#include "engine.hpp"

namespace magcal::detail {
namespace {

// BIC difference that counts as strong evidence for the richer model (Kass & Raftery: > 10 is
// "very strong").
constexpr double kBicMargin = 10.0;
// `auto` with an identified richest (full) model: a simpler model is not fitted at all when its
// BIC, predicted from the full fit alone, trails by more than this. The prediction is the Wald
// statistic W of the simpler model's constraints (off-diagonals zero; for `offset` also equal
// diagonals) under the full fit's covariance: to first order the simpler model's least-squares
// RSS exceeds the full one's by W·σ̂² (σ̂² = RSS/(n − p)), so its BIC trails by
// n·ln(1 + W/(n − p)) − Δp·ln n. Ten times kBicMargin: that prediction would have to be off by 90
// for the choice to change (tests/fit: within 0.1 % of explicit fits over gaps of 119–3,336). Real
// sensors (soft iron) trail by thousands; isotropic or axis-aligned data by less, and are fitted.
constexpr double kWaldSkipMargin = 100.0;
// When a richer but unidentified model fits better by more than this rms (fraction of F), the
// simpler model's error is systematic soft iron: ≈ 0.2° of heading at 0.3 %.
constexpr double kMaxMisfitFraction = 0.003;

enum class CandidateState { not_fitted, fitted };

struct Candidate {
  Model model = Model::offset;
  CandidateState state = CandidateState::fitted;
  ModelFit fit;                  // state fitted
  double predicted_bic_gap = 0;  // state not_fitted: BIC behind the full fit (see kWaldSkipMargin)
  std::string why_unidentified;  // empty iff fitted and identified by the samples

  bool identified() const { return state == CandidateState::fitted && why_unidentified.empty(); }
};

std::string_view name(Model m) { return to_string(m); }

// Why a fit does not identify its model (empty when it does).
std::string unidentified_because(const ModelFit& f) {
  if (!f.valid) return "the fit is not an ellipsoid";
  if (f.singular) return "some parameters are not determined by the samples (singular JᵀJ)";
  // (An extreme axis ratio is not a lack of identification: it is judged in the verdict as
  // implausible_soft_iron, so a client learns the sensor looks broken rather than "move more".)
  const double so = f.offset_std.maxCoeff() / f.field, sr = f.radii_std.maxCoeff() / f.field;
  if (so > kMaxOffsetStdFraction)
    return format("offset 1σ %.2f %% of F exceeds %.2f %%", 100 * so, 100 * kMaxOffsetStdFraction);
  if (sr > kMaxRadiusStdFraction)
    return format("radius 1σ %.2f %% of F exceeds %.2f %%", 100 * sr, 100 * kMaxRadiusStdFraction);
  return {};
}

Candidate fitted(ModelFit f) {
  Candidate c;
  c.model = f.model;
  c.state = CandidateState::fitted;
  c.why_unidentified = unidentified_because(f);
  c.fit = std::move(f);
  return c;
}

Candidate not_fitted(Model model, double predicted_bic_gap) {
  Candidate c;
  c.model = model;
  c.state = CandidateState::not_fitted;
  c.predicted_bic_gap = predicted_bic_gap;
  c.why_unidentified = "not fitted (the full model is far better)";
  return c;
}

// BIC by which `simpler` would trail the identified full fit `full`, predicted from `full` alone
// (see kWaldSkipMargin); nullopt when the constraints' covariance is not positive definite.
std::optional<double> predicted_bic_gap(const ModelFit& full, Model simpler) {
  if (full.p != 9 || full.theta.size() != 9 || full.theta_cov.rows() != 9) return std::nullopt;
  // Rows of R in R·θ = 0: off-diagonals θ₆..θ₈ = 0; for offset also θ₃ = θ₄ = θ₅.
  Eigen::MatrixXd r = Eigen::MatrixXd::Zero(simpler == Model::offset ? 5 : 3, 9);
  for (int k = 0; k < 3; ++k) r(k, 6 + k) = 1.0;
  if (simpler == Model::offset) {
    r(3, 3) = 1.0, r(3, 4) = -1.0;
    r(4, 3) = 1.0, r(4, 5) = -1.0;
  }
  const Eigen::VectorXd violation = r * full.theta;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(r * full.theta_cov * r.transpose());
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || !(ldlt.vectorD().minCoeff() > 0.0))
    return std::nullopt;
  const double wald = violation.dot(ldlt.solve(violation));
  const double extra_parameters = double(r.rows());
  const double n = full.n_all;
  return n * std::log1p(wald / (n - full.p)) - extra_parameters * std::log(n);
}

// The candidates, simplest first (see the header). Once the richest is identified every fitted
// candidate is judged on all N samples: a subsample's BIC extrapolated to N would credit a richer
// model with N/n times the subsample's noise (under an isotropic sensor the diagonal model's RSS
// drop is ≈ χ²₃·σ̂² on the subsample, N/n times that after extrapolation, and past N ≈ 20,000
// that beats the 3·ln N penalty).
std::vector<Candidate> fit_candidates(const Prepared& prep, Model requested, bool robust,
                                      bool* richest_identified) {
  const bool subsample_is_all = prep.sub.size() == prep.raw.size();
  const Model order[3] = {Model::offset, Model::diagonal, Model::full};
  const int richest = requested == Model::automatic ? 2 : int(requested);  // enum order = richness
  std::vector<Candidate> candidates;
  Handover handover;
  *richest_identified = false;
  for (int k = richest; k >= 0; --k) {
    if (prep.raw.size() <= std::size_t(param_count(order[k]))) continue;
    const bool first = candidates.empty();
    if (!first && *richest_identified) {
      // An explicit request the samples identify is the answer: simpler fits would not be used.
      if (requested != Model::automatic) continue;
      const std::optional<double> gap = predicted_bic_gap(candidates.back().fit, order[k]);
      if (gap && *gap > kWaldSkipMargin) {
        candidates.insert(candidates.begin(), not_fitted(order[k], *gap));
        continue;
      }
    }
    ModelFit f = solve(prep, order[k], robust, subsample_is_all, first ? &handover : nullptr,
                       first ? nullptr : &handover);
    if (first) {
      if (!f.valid) handover.weights.clear();
      handover.has_start = *richest_identified = unidentified_because(f).empty();
      handover.b = f.b;
      handover.m = f.m;
    }
    if (*richest_identified && !subsample_is_all) f = polish_on_all(prep, f);
    candidates.insert(candidates.begin(), fitted(std::move(f)));
  }
  return candidates;
}

// Index of the chosen candidate (see the header), with the reason in `choice`.
int pick(const std::vector<Candidate>& cs, Model requested, Choice& choice) {
  if (requested != Model::automatic && cs.back().identified()) {
    choice.reason = "requested " + std::string(name(requested)) + "; the samples identify it";
    return int(cs.size()) - 1;
  }
  int chosen = -1;
  for (int k = 0; k < int(cs.size()); ++k) {
    if (!cs[k].identified()) continue;
    if (chosen < 0 || cs[chosen].fit.bic - cs[k].fit.bic > kBicMargin) chosen = k;
  }
  if (chosen < 0) {
    choice.reason = "no model is identified by these samples (" + cs[0].why_unidentified +
                    "); showing the offset-only fit";
    return 0;
  }
  if (requested != Model::automatic) {
    choice.reason = "requested " + std::string(name(requested)) + " is not identified (" +
                    cs.back().why_unidentified + "); fell back to " +
                    std::string(name(cs[chosen].model));
    choice.notes.push_back(choice.reason);
    return chosen;
  }
  choice.reason = "auto: " + std::string(name(cs[chosen].model)) + " chosen";
  for (int k = 0; k < int(cs.size()); ++k) {
    if (k == chosen) continue;
    const std::string mk(name(cs[k].model));
    if (cs[k].state == CandidateState::not_fitted)
      choice.reason += "; " + mk +
                       format(
                           " BIC ≈ %+.0f relative to full (Wald statistic of its "
                           "constraints on the full fit; not fitted)",
                           cs[k].predicted_bic_gap);
    else if (!cs[k].identified())
      choice.reason += "; " + mk + " not identified: " + cs[k].why_unidentified;
    else
      choice.reason += "; " + mk +
                       format(" BIC %+.1f relative to it (a richer model must be below −%.0f)",
                              cs[k].fit.bic - cs[chosen].fit.bic, kBicMargin);
  }
  return chosen;
}

// Does a richer (even unidentified) fit show that the chosen model misfits? Sets
// choice.inadequate and its explanation.
void check_adequacy(const std::vector<Candidate>& cs, int chosen, Choice& choice) {
  const ModelFit& simple = cs[chosen].fit;
  for (int k = chosen + 1; k < int(cs.size()); ++k) {
    if (cs[k].state != CandidateState::fitted || !cs[k].fit.valid) continue;
    const ModelFit& rich = cs[k].fit;
    const double misfit =
        std::sqrt(std::max(0.0, simple.rmse * simple.rmse - rich.rmse * rich.rmse));
    if (simple.bic - rich.bic > kBicMargin && misfit > kMaxMisfitFraction * simple.field) {
      choice.inadequate = true;
      choice.inadequacy = std::string(name(rich.model)) + " model fits much better (rms misfit " +
                          format("%.2f %% of F", 100 * misfit / simple.field) +
                          ") but is not identified by these samples: soft iron is present that " +
                          "the trajectory cannot pin down; rotate about all three axes";
      return;
    }
  }
}

}  // namespace

Choice choose(const Prepared& prep, Model requested, bool robust) {
  bool richest_identified = false;
  std::vector<Candidate> candidates = fit_candidates(prep, requested, robust, &richest_identified);
  assert(!candidates.empty());  // validate_options: more samples than the requested parameters
  Choice choice;
  const int chosen = pick(candidates, requested, choice);
  check_adequacy(candidates, chosen, choice);
  // The chosen fit on all N samples: already so when the richest model was identified (every
  // candidate was polished on all N) or when the subsample is all the samples.
  ModelFit& fit = candidates[chosen].fit;
  const bool on_all = prep.sub.size() == prep.raw.size() || richest_identified;
  choice.fit = on_all ? std::move(fit) : polish_on_all(prep, fit);
  return choice;
}

}  // namespace magcal::detail
