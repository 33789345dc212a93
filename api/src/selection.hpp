// selection.hpp — which calibration of a device a read hands out: the one place every route that
// serves a calibration (GET …/calibration, the export formats) selects it (private to api/src).
//
// Selection: ?at=RFC3339 with ?policy=before|after|nearest (default before; policy needs at) picks
// the accepted calibration by recorded time (storage's TimePolicy); none picks the current one.
#pragma once

#include <optional>
#include <string>
#include <variant>

#include "magcal/api/problem.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/api/service.hpp"
#include "magcal/storage.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::api {

// Which calibration of a device a read asks for (see the header above).
struct CalibrationSelector {
  std::optional<int64_t> at_us;
  std::string policy_name = "before";  // as given (for the answer's `policy`)
  storage::TimePolicy policy = storage::TimePolicy::before;
  // The current calibration as stored: the answer that may be cached per device.
  bool plain() const { return !at_us; }
};

// Takes the query (check_query already refused undeclared parameters); returns the selector or
// the 400 invalid-parameter problem (bad time, policy without at, unknown policy).
std::variant<CalibrationSelector, Problem> parse_calibration_selector(const Query& query);

struct SelectedCalibration {
  storage::CalibrationRow row;      // as stored
  std::optional<wire::FetchAt> at;  // set with ?at=
  // The stored document read back; nullopt when it does not read back (a damaged row: GET
  // …/calibration still serves its text as is, an export is refused with 503).
  std::optional<Calibration> calibration;
};

// Runs the selection above.
//   takes    the service context, a valid device id and the parsed selector;
//   returns  the selected calibration, or the problem: 404 no-calibration (none accepted, none on
//            that side of at), 503 for storage failures.
std::variant<SelectedCalibration, Problem> select_calibration(ServiceContext& context,
                                                              const std::string& device_id,
                                                              const CalibrationSelector& selector);

// The body of GET …/calibration for a selection: the stored document verbatim.
std::string render_selected(const SelectedCalibration& selected);

}  // namespace magcal::api
