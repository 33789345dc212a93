// selection.hpp — which calibration of a device a read hands out, and at which temperature: the
// one place every route that serves a calibration (GET …/calibration, the export formats) selects
// it (private to api/src).
//
// Selection: ?at= with ?policy= picks the accepted calibration by recorded time (storage's
// TimePolicy), none the current one. ?temperature_c=T then compensates its offset to T with the
// device's thermal model (magcal/thermal.hpp), fitted from the device's whole accepted history
// (the newest knowledge of the sensor, also for a calibration picked with ?at=):
//   inside range_c                     compensated, extrapolated: false
//   within the margin beyond range_c   compensated, extrapolated: true
//     (kExtrapolationMarginFraction of the span, 10 %)
//   farther out                        422 temperature-out-of-range
//   no identified model                422 no-thermal-model with the model's reason
//   calibration without temperature    422 no-calibration-temperature
// Never silently the plain offset: a client that asked for T gets T's offset or a refusal.
// The compensated calibration keeps the stored alignment block: the thermal model moves the offset
// only, so soft_iron — and with it the calibrated frame the alignment maps to the accelerometer's —
// is the one the alignment was fitted with (docs/api-contract.md, "Calibration fetch").
#pragma once

#include <optional>
#include <string>
#include <variant>

#include <nlohmann/json.hpp>

#include "handlers.hpp"
#include "magcal/api/problem.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/api/service.hpp"
#include "magcal/storage.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::api {

struct SelectedCalibration {
  storage::CalibrationRow row;                // as stored (row.calibration_json: its document)
  std::optional<wire::FetchAt> at;            // set with ?at=
  std::optional<wire::FetchThermal> thermal;  // set with ?temperature_c=
  // The stored document read back (read_stored_document) with its offset compensated: set
  // exactly when `thermal` is. Without ?temperature_c= the document is not read here: GET
  // …/calibration serves the stored text as is, and an export reads it (selected_document).
  std::optional<StoredDocument> compensated;
};

// Runs the selection above.
//   takes    the service context, a valid device id and the parsed selector;
//   returns  the selected calibration, or the problem: 404 no-calibration (none accepted, none on
//            that side of at), 422 for a refused compensation (problem_from_thermal_refusal),
//            503 for storage failures.
std::variant<SelectedCalibration, Problem> select_calibration(ServiceContext& context,
                                                              const std::string& device_id,
                                                              const CalibrationSelector& selector);

// The batch's meta object as stored (the JSON value the client sent); {} for a damaged column.
nlohmann::json stored_meta(const storage::CalibrationRow& row);

// The document of a selection, for a route that needs it parsed (the exports): the compensated
// one (moved out of `selected`), else the stored one read back — or read_stored_document's 503
// when it does not read back (a damaged row).
std::variant<StoredDocument, Problem> selected_document(SelectedCalibration& selected);

// The body of GET …/calibration for a selection: the stored document verbatim when not
// compensated (byte-identical to what the upload stored), else the compensated document.
std::string render_selected(const SelectedCalibration& selected);

}  // namespace magcal::api
