// selection.cpp — the calibration selection (see selection.hpp for the rules).
#include "selection.hpp"

#include <cassert>

#include "drift.hpp"
#include "handlers.hpp"
#include "magcal/wire.hpp"

namespace magcal::api {
namespace {

// "device 'x' has no accepted calibration[ recorded at or before T]".
std::string no_calibration_detail(const std::string& device_id, const CalibrationSelector& s) {
  std::string detail = "device '" + device_id + "' has no accepted calibration";
  if (s.at_us) {
    const char* side = s.policy == storage::TimePolicy::before  ? " recorded at or before "
                       : s.policy == storage::TimePolicy::after ? " recorded at or after "
                                                                : " near ";
    detail += side + wire::format_rfc3339(*s.at_us);
  }
  return detail;
}

// Compensates `selected`'s offset to `temperature_c` with the device's model, or the refusal.
std::optional<Problem> compensate_to(ServiceContext& context, const std::string& device_id,
                                     double temperature_c, SelectedCalibration* selected) {
  auto model = drift::device_thermal_model(context, device_id);
  if (auto* p = std::get_if<Problem>(&model)) return *p;
  const ThermalModel& m = std::get<ThermalModel>(model);
  const storage::CalibrationRow& row = selected->row;
  auto read = read_stored_document(row);
  if (auto* unreadable = std::get_if<Problem>(&read)) return *unreadable;
  StoredDocument& document = std::get<StoredDocument>(read);
  Calibration& c = document.calibration;
  const DriftPoint point = drift_point(c, row.recorded_at_us, row.temperature_c, row.batch_id);
  ThermalResult result = compensate(m, point, temperature_c);
  if (auto* refusal = std::get_if<ThermalRefusal>(&result))
    return problem_from_thermal_refusal(*refusal, device_id);
  const ThermalCompensation& done = std::get<ThermalCompensation>(result);
  wire::FetchThermal& t = selected->thermal.emplace();
  t.temperature_c = done.temperature_c;
  t.offset_at_reference = done.offset_at_reference;
  t.offset_std = done.offset_std;
  t.extrapolated = done.extrapolated;
  t.uncompensated_offset = c.offset;
  t.calibration_temperature_c = row.temperature_c;
  t.reference_c = m.reference_c;
  t.order = m.order;
  t.unit = c.unit;
  c.offset = done.offset;
  selected->compensated = std::move(document);
  return std::nullopt;
}

}  // namespace

nlohmann::json stored_meta(const storage::CalibrationRow& row) {
  nlohmann::json meta = nlohmann::json::parse(row.meta_json, nullptr, false);
  return meta.is_object() ? meta : nlohmann::json::object();
}

std::variant<SelectedCalibration, Problem> select_calibration(ServiceContext& context,
                                                              const std::string& device_id,
                                                              const CalibrationSelector& selector) {
  auto row = context.db.current_calibration(device_id, selector.at_us, selector.policy);
  if (!row.ok()) {
    if (row.status.code == storage::StatusCode::not_found)
      if (auto missing = unknown_device(context, device_id)) return *missing->problem;
    return storage_failure(context, row.status, "no-calibration",
                           no_calibration_detail(device_id, selector));
  }
  SelectedCalibration selected;
  selected.row = std::move(*row.value);
  if (selector.at_us)
    selected.at =
        wire::FetchAt{*selector.at_us, selector.policy_name,
                      static_cast<double>(*selector.at_us - selected.row.recorded_at_us) / 1e6};
  if (selector.temperature_c)
    if (auto p = compensate_to(context, device_id, *selector.temperature_c, &selected)) return *p;
  return selected;
}

std::string render_selected(const SelectedCalibration& selected) {
  const storage::CalibrationRow& row = selected.row;
  wire::CalibrationFetch fetch;
  fetch.device_id = row.device_id;
  fetch.batch_id = row.batch_id;
  fetch.recorded_at_us = row.recorded_at_us;
  fetch.created_at_us = row.created_at_us;
  fetch.temperature_c = row.temperature_c;
  fetch.accepted = row.accepted;
  fetch.at = selected.at;
  fetch.suit_id = row.suit_id;
  fetch.thermal = selected.thermal;
  fetch.meta = stored_meta(row);
  if (!selected.thermal) return wire::render_calibration_fetch(fetch, row.calibration_json);
  assert(selected.compensated);
  const StoredDocument& document = *selected.compensated;
  return wire::render_calibration_fetch(
      fetch, dump(wire::to_json(document.calibration, document.alignment)));
}

std::variant<StoredDocument, Problem> selected_document(SelectedCalibration& selected) {
  if (selected.compensated) return std::move(*selected.compensated);
  return read_stored_document(selected.row);
}

}  // namespace magcal::api
