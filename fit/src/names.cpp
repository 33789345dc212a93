// Wire names of the engine's enums and unit conversions (magcal/fit.hpp, magcal/alignment.hpp).
// Stable strings: they are part of the public contract (docs/api-contract.md).
#include <array>
#include <utility>

#include "magcal/alignment.hpp"
#include "magcal/fit.hpp"

namespace magcal {
namespace {

template <class E, std::size_t N>
std::optional<E> parse_from(const std::array<std::pair<E, std::string_view>, N>& table,
                            std::string_view text) {
  for (const auto& [value, name] : table)
    if (name == text) return value;
  return std::nullopt;
}
template <class E, std::size_t N>
std::string_view name_of(const std::array<std::pair<E, std::string_view>, N>& table, E value) {
  for (const auto& [v, name] : table)
    if (v == value) return name;
  return "unknown";
}

constexpr std::array<std::pair<Unit, std::string_view>, 5> kUnits{{
    {Unit::microtesla, "uT"},
    {Unit::nanotesla, "nT"},
    {Unit::milligauss, "mG"},
    {Unit::gauss, "G"},
    {Unit::counts, "counts"},
}};
constexpr std::array<std::pair<Model, std::string_view>, 4> kModels{{
    {Model::offset, "offset"},
    {Model::diagonal, "diagonal"},
    {Model::full, "full"},
    {Model::automatic, "auto"},
}};
constexpr std::array<std::pair<Reason, std::string_view>, 9> kReasons{{
    {Reason::too_few_samples, "too_few_samples"},
    {Reason::insufficient_coverage, "insufficient_coverage"},
    {Reason::degenerate_geometry, "degenerate_geometry"},
    {Reason::residual_too_high, "residual_too_high"},
    {Reason::implausible_field, "implausible_field"},
    {Reason::implausible_soft_iron, "implausible_soft_iron"},
    {Reason::uncertainty_too_high, "uncertainty_too_high"},
    {Reason::alignment_unobservable, "alignment_unobservable"},
    {Reason::inconsistent_dip, "inconsistent_dip"},
}};
constexpr std::array<std::pair<AccelConvention, std::string_view>, 2> kAccelConventions{{
    {AccelConvention::specific_force, "specific_force"},
    {AccelConvention::gravity, "gravity"},
}};
constexpr std::array<std::pair<Handedness, std::string_view>, 2> kHandedness{{
    {Handedness::right, "right"},
    {Handedness::left, "left"},
}};
constexpr std::array<std::pair<Hemisphere, std::string_view>, 2> kHemispheres{{
    {Hemisphere::north, "north"},
    {Hemisphere::south, "south"},
}};
constexpr std::array<std::pair<FitErrorCode, std::string_view>, 4> kErrors{{
    {FitErrorCode::non_finite, "non_finite"},
    {FitErrorCode::too_few_samples, "too_few_samples"},
    {FitErrorCode::degenerate_samples, "degenerate_samples"},
    {FitErrorCode::invalid_option, "invalid_option"},
}};

}  // namespace

std::string_view to_string(Unit unit) { return name_of(kUnits, unit); }
std::optional<Unit> parse_unit(std::string_view text) { return parse_from(kUnits, text); }
std::string_view to_string(Model model) { return name_of(kModels, model); }
std::optional<Model> parse_model(std::string_view text) { return parse_from(kModels, text); }
std::string_view to_string(Reason reason) { return name_of(kReasons, reason); }
std::optional<Reason> parse_reason(std::string_view text) { return parse_from(kReasons, text); }
std::string_view to_string(FitErrorCode code) { return name_of(kErrors, code); }
std::string_view to_string(AccelConvention convention) {
  return name_of(kAccelConventions, convention);
}
std::optional<AccelConvention> parse_accel_convention(std::string_view text) {
  return parse_from(kAccelConventions, text);
}
std::string_view to_string(Handedness handedness) { return name_of(kHandedness, handedness); }
std::optional<Handedness> parse_handedness(std::string_view text) {
  return parse_from(kHandedness, text);
}
std::string_view to_string(Hemisphere hemisphere) { return name_of(kHemispheres, hemisphere); }
std::optional<Hemisphere> parse_hemisphere(std::string_view text) {
  return parse_from(kHemispheres, text);
}

std::optional<double> microtesla_per_unit(Unit unit) {
  switch (unit) {
    case Unit::microtesla: return 1.0;
    case Unit::nanotesla: return 1e-3;
    case Unit::milligauss: return 0.1;
    case Unit::gauss: return 100.0;
    case Unit::counts: return std::nullopt;
  }
  return std::nullopt;
}

}  // namespace magcal
