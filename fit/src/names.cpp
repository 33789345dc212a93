// Wire names of the engine's enums and unit conversions (magcal/fit.hpp). Stable strings: they
// are part of the public contract (docs/api-contract.md).
#include <array>
#include <utility>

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
constexpr std::array<std::pair<Reason, std::string_view>, 7> kReasons{{
    {Reason::too_few_samples, "too_few_samples"},
    {Reason::insufficient_coverage, "insufficient_coverage"},
    {Reason::degenerate_geometry, "degenerate_geometry"},
    {Reason::residual_too_high, "residual_too_high"},
    {Reason::implausible_field, "implausible_field"},
    {Reason::implausible_soft_iron, "implausible_soft_iron"},
    {Reason::uncertainty_too_high, "uncertainty_too_high"},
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
