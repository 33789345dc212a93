// selection.cpp — the calibration selection (see selection.hpp for the rules).
#include "selection.hpp"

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

Problem bad_selector(std::string detail) { return {400, "invalid-parameter", std::move(detail)}; }

}  // namespace

std::variant<CalibrationSelector, Problem> parse_calibration_selector(const Query& query) {
  CalibrationSelector selector;
  auto at = query_time(query, "at");
  if (auto* p = std::get_if<Problem>(&at)) return *p;
  if (auto* t = std::get_if<int64_t>(&at)) selector.at_us = *t;
  if (std::optional<std::string> policy = query_value(query, "policy")) {
    if (!selector.at_us) return bad_selector("policy needs at=RFC3339");
    if (*policy == "before")
      selector.policy = storage::TimePolicy::before;
    else if (*policy == "after")
      selector.policy = storage::TimePolicy::after;
    else if (*policy == "nearest")
      selector.policy = storage::TimePolicy::nearest;
    else
      return bad_selector("policy must be before, after or nearest");
    selector.policy_name = *policy;
  }
  return selector;
}

std::variant<SelectedCalibration, Problem> select_calibration(ServiceContext& context,
                                                              const std::string& device_id,
                                                              const CalibrationSelector& selector) {
  auto row = context.db.current_calibration(device_id, selector.at_us, selector.policy);
  if (!row.ok())
    return storage_failure(context, row.status, "no-calibration",
                           no_calibration_detail(device_id, selector));
  SelectedCalibration selected;
  selected.row = std::move(*row.value);
  selected.calibration = stored_calibration(selected.row);
  if (selector.at_us)
    selected.at =
        wire::FetchAt{*selector.at_us, selector.policy_name,
                      static_cast<double>(*selector.at_us - selected.row.recorded_at_us) / 1e6};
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
  return wire::render_calibration_fetch(fetch, row.calibration_json);
}

}  // namespace magcal::api
