// fit/src/acceptance.hpp — the acceptance thresholds of a calibration: each value and why.
// Internal. The verdict (verdict.cpp) applies all of them; model choice (model_choice.cpp) applies
// the two uncertainty limits too, because a model whose parameters are that uncertain is not
// identified by the samples.
#pragma once

#include <cstddef>

namespace magcal::detail {

// Acceptance needs ~10 samples per full-model parameter and one per coverage cell: below this
// the robust scale and the covariance themselves are too noisy to trust (ArduPilot asks 300).
inline constexpr std::size_t kMinAcceptSamples = 100;
// Share of the 100 cells that must hold samples. One 360° turn about each body axis (the
// minimal procedure that must be accepted) covers ≈ 40 % of the cells; a single short figure-8
// covers ≈ 10–20 %. Coverage is a coarse first gate; identification is judged by the
// uncertainty (below), which is what actually detects a patch.
inline constexpr double kMinCoverageFraction = 0.25;
// Samples whose thinnest spread (normal to their best plane) is below this ratio of the largest
// spread (both rms) lie nearly in a plane: an ellipsoid is not identified by them.
inline constexpr double kMinThicknessRatio = 0.1;
// RMS residual as % of F. ArduPilot accepts 16 mG ≈ 3 % of a 50 µT field; NXP calls ≤ 3.5 %
// "good". Real hand tumbles of MEMS sensors after a good fit are 0.5–2 %.
inline constexpr double kMaxRmsePct = 3.0;
// Earth's field is 25–65 µT at the surface; 15–100 µT allows indoor and near-structure fields.
inline constexpr double kMinFieldMicrotesla = 15.0;
inline constexpr double kMaxFieldMicrotesla = 100.0;
// Fitted F vs the reference field: ArduPilot's 1/1.5–1.5 (sensor gain error + local anomalies).
inline constexpr double kMaxFieldRatio = 1.5;
// Largest/smallest radius of the calibrated ellipsoid. Most MEMS axis gains differ by ≲ 20 %,
// but the QMC5883L of the evaluation set (qmc5883l_tomisuarez) has a genuine ratio of 2.2 (its
// authors' own fit agrees); ArduPilot allows diagonal gains of 0.2–5. Above 3 it is a squeezed,
// degenerate fit, not soft iron.
inline constexpr double kMaxAxisRatio = 3.0;
// 1σ of each offset component and each radius as a fraction of F. 1 % of F is the repeatability
// the reference study measured by repeating calibrations (0.33–0.55 µT RMSE at ≈ 50 µT); an offset
// error of 1 % of F tilts a heading by ≈ 0.6°/cos(inclination). Well-covered recordings reach
// 0.05–0.3 %; a patch of the sphere gives several %.
inline constexpr double kMaxOffsetStdFraction = 0.01;
inline constexpr double kMaxRadiusStdFraction = 0.01;

}  // namespace magcal::detail
