// magcal/thermal.hpp — a temperature model of a device's hard-iron offset, fitted from its
// accepted calibrations, and the offset of a calibration compensated to another temperature.
//
// Eigen-free, HTTP-free: plain std:: types at the boundary (Eigen only inside thermal.cpp).
//
// Why. The largest physical cause of an offset change is temperature: PX4 reports ≈ 10 µT over
// 0–45 °C for an IST8310 and ships a per-axis cubic (TC_M*). A calibration made at 20 °C and used
// at 40 °C carries that change as an error; and two calibrations at different temperatures differ
// by it without the sensor having changed.
//
// Model
// -----
// Per offset axis a, over the calibrations i that have a temperature Tᵢ:
//
//     b_a(Tᵢ) = Σₖ₌₀..ₚ β_{k,a} (Tᵢ − T₀)ᵏ + uᵢ + eᵢ,   Var = τ² + v_{i,a}
//
// with T₀ = reference_c, the middle of the calibrated range; τ² the between-session scatter and
// v_{i,a} the fit's formal variance (magcal/series.hpp). The order p (0–3) is common to the axes.
//
// Fit, for each order p the rules below allow:
//   1. ordinary least squares gives the residuals and the hat matrix H; the moment estimate
//      τ̂² = Σₐ (RSSₐ − Σᵢ v_{i,a}(1 − Hᵢᵢ)) / (3(n − p − 1)) (clamped at 0) is blended with the
//      prior (series.hpp) with 3(n − p − 1) degrees of freedom;
//   2. weighted least squares with weights 1/(τ² + v_{i,a}) gives β and its covariance
//      (XᵀWX)⁻¹ per axis — the coefficients' 1σ;
//   3. BIC = −2 ln L + (3(p + 1) + 1)·ln(3n), L the Gaussian likelihood at these estimates.
// The order with the lowest BIC wins. Computation is on T scaled to [−1, 1] (a cubic over 40 °C
// would otherwise span 10⁵ in its columns); coefficients are returned per °Cᵏ.
//
// Which orders may be tried (the span-and-count rule)
// ---------------------------------------------------
// Order p ≥ 1 needs all of:
//   - at least kCalibrationsPerCoefficient·(p + 1) calibrations (as many spare equations as
//     coefficients per axis; linear 4, quadratic 6, cubic 8);
//   - at least p + 2 distinct temperatures (kTemperatureResolutionC apart);
//   - a span of at least p·kSpanPerOrderC (linear 8 °C, quadratic 16 °C, cubic 24 °C).
// So no cubic from three points 2 °C apart, however well they fit. The model is `identified`
// when order 1 is allowed — the data could have shown a temperature dependence — even when the
// evidence then chooses order 0 (the offset does not depend on temperature beyond the
// repeatability over range_c).
//
// Extrapolation rule
// ------------------
// range_c = [lowest, highest] calibration temperature. A temperature inside it is answered; within
// kExtrapolationMarginFraction of the span beyond either end it is answered and flagged
// `extrapolated`; farther out it is refused (a polynomial's error grows as the p-th power of the
// distance beyond its data, and nothing bounds it there).
//
// Compensating a calibration to T (what GET calibration?temperature_c=T answers)
// ------------------------------------------------------------------------------
// Anchored to that calibration: offset(T) = b_cal + m(T) − m(T_cal), where m is the model and
// T_cal the calibration's temperature; offset_at_reference = b_cal − (m(T_cal) − m(T₀)). The
// intercept cancels, so a re-mounted sensor (new offset, same thermal behaviour) is compensated
// correctly. Its 1σ per axis: √(v_cal + τ² + gᵀCg), g = basis(T) − basis(T_cal), C the
// coefficients' covariance — the calibration's own 1σ, the session scatter (the offset as an
// estimate of the sensor's offset at T, not of this one session's), and the model's uncertainty
// about the change from T_cal to T.
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "magcal/series.hpp"

namespace magcal {

// Spare equations per coefficient an order needs (per axis): with fewer, a polynomial fits the
// session scatter instead of the temperature.
inline constexpr int kCalibrationsPerCoefficient = 2;
// Temperature span each polynomial order needs. 24 °C for the cubic is PX4's SYS_CAL_TDEL (the
// temperature rise its thermal calibration demands before fitting its cubic); a linear term needs
// a third of that, a quadratic two thirds.
inline constexpr double kSpanPerOrderC = 8.0;
// Two calibration temperatures closer than this count as one level (sensor die temperature
// readouts of MEMS magnetometers resolve ≈ 0.1–1 °C).
inline constexpr double kTemperatureResolutionC = 0.5;
// Margin beyond range_c, as a fraction of its span, that is answered flagged `extrapolated`. At
// 10 % a cubic's prediction variance beyond the edge stays within ≈ 3× its value at the edge.
inline constexpr double kExtrapolationMarginFraction = 0.1;
// Highest polynomial order tried (PX4's model).
inline constexpr int kMaxThermalOrder = 3;

struct ThermalModel {
  bool identified = false;
  std::string reason;            // why not identified, or the evidence for the order chosen
  Unit unit = Unit::microtesla;  // of the offsets and coefficients (the newest calibration's)
  int order = 0;                 // 0–3, valid when identified
  double reference_c = 0.0;      // T₀, the middle of range_c
  // coefficients[k][a]: β_{k,a} in unit/°Cᵏ, k = 0..order (coefficients[0] = offset at T₀).
  std::vector<Vec3> coefficients;
  std::vector<Vec3> coefficients_std;  // their 1σ, same layout
  // Per axis, the (order+1)² covariance of that axis's coefficients, row-major.
  std::array<std::vector<double>, 3> coefficient_cov;
  std::array<double, 2> range_c{};      // lowest and highest calibration temperature used
  std::size_t calibrations = 0;         // calibrations with a temperature that were used
  std::size_t without_temperature = 0;  // same-unit calibrations left out for having none
  std::size_t left_out_units = 0;       // calibrations of the other unit family (series.hpp)
  Vec3 residual_rms{};                  // rms of b − m(T) per axis over the calibrations used
  ScatterEstimate scatter;              // τ about the curve: the weights of the fit
  std::vector<double> bic;  // per order tried (index = order); NaN where the rule forbade it
};

// Fits the model (header comment). Takes a device's accepted calibrations oldest first (any
// units: the unit rule applies; points without temperature are left out and counted). Returns a
// model; identified == false with a reason when the data cannot support one. Never throws for
// any input (non-finite numbers leave the point out).
ThermalModel fit_thermal(std::span<const DriftPoint> oldest_first);

// Where a temperature lies relative to the model's range (extrapolation rule above).
enum class ThermalRange { inside, margin, outside };
ThermalRange thermal_range(const ThermalModel& model, double temperature_c);

// The model's own offset at T: m(T) and its 1σ from the coefficients' covariance (the mean offset
// of the sensor at T, session scatter excluded). nullopt when the model is not identified or T is
// outside range_c plus the margin.
struct ThermalOffset {
  double temperature_c = 0.0;
  Vec3 offset{};
  Vec3 offset_std{};
  bool extrapolated = false;
};
std::optional<ThermalOffset> thermal_offset(const ThermalModel& model, double temperature_c);

// A calibration's offset compensated to T (header comment), in the calibration's unit.
struct ThermalCompensation {
  double temperature_c = 0.0;
  Vec3 offset{};               // at temperature_c: what a client applies at that temperature
  Vec3 offset_at_reference{};  // the calibration's offset brought to reference_c
  Vec3 offset_std{};           // 1σ of `offset`
  bool extrapolated = false;   // temperature_c or the calibration's own lies in the margin
};
enum class ThermalRefusalCode {
  not_identified,       // no model: the offset cannot be compensated (not silently left as is)
  unit_mismatch,        // the calibration is in counts and the model physical, or the reverse
  no_temperature,       // the calibration has no temperature to compensate from
  outside_range,        // T (or the calibration's temperature) beyond range_c plus the margin
  invalid_temperature,  // not finite
};
struct ThermalRefusal {
  ThermalRefusalCode code;
  std::string reason;  // human, names the numbers (range, margin)
};
using ThermalResult = std::variant<ThermalCompensation, ThermalRefusal>;

// Takes a model and one calibration (its offset, formal 1σ, temperature) and a temperature;
// returns the compensation or why it is refused. Never throws.
ThermalResult compensate(const ThermalModel& model, const DriftPoint& calibration,
                         double temperature_c);

// m(T) − m(T₀) per axis: what compensation to T₀ subtracts. Precondition: model identified.
Vec3 thermal_change_from_reference(const ThermalModel& model, double temperature_c);
// 1σ per axis of the model's change m(to) − m(from), from the coefficients' covariance (the
// intercept cancels). Precondition: model identified.
Vec3 thermal_change_std(const ThermalModel& model, double from_c, double to_c);

}  // namespace magcal
