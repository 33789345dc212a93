// drift.hpp — what the drift and thermal analyses (fit/'s analyse_drift, fit_thermal) say about
// stored calibrations, for the routes (private to api/src): the window of calibrations they read,
// the staleness settings of a request, a member's readiness, the drift verdict of a new upload and
// the device's thermal model.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "magcal/api/problem.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/api/service.hpp"
#include "magcal/drift.hpp"
#include "magcal/storage.hpp"
#include "magcal/thermal.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::api::drift {

// How many of a device's newest accepted calibrations the default window holds. Bounds what every
// upload reads and parses (its drift verdict is computed over this window) for a device
// calibrated before every take for years. 200 keeps the analyses' statistical power: the
// between-session scatter τ is then known to ≈ 1/√(2·199) = 5 %, and a thermal model over 200
// sessions is limited by the temperatures visited, not by their number.
constexpr int kDefaultWindowCalibrations = 200;

// Which accepted calibrations of a device an analysis reads: [since, until] and/or the last N.
// The default (all unset) is the window of GET …/drift without parameters, of an upload's drift
// verdict and of the thermal model: the device's newest kDefaultWindowCalibrations accepted
// calibrations.
struct Window {
  std::optional<int64_t> since_us;
  std::optional<int64_t> until_us;
  std::optional<int> last_n;
};

// The window's calibrations as DriftPoints, oldest first, in their stored units (the analyses
// apply the unit rule themselves). A row whose stored document does not read back is skipped.
// Points come from context.drift_points where it holds them, else from the stored rows (which are
// then added to it): the same points either way.
// Returns the points (empty for an unknown device) or the storage problem. With `newest`, also
// the batch id of the window's newest calibration (skipped or not; nullopt for an empty window):
// for an unbounded or last_n window, the device's current calibration in the same read.
std::variant<std::vector<DriftPoint>, Problem> window_points(
    ServiceContext& context, const std::string& device_id, const Window& window = {},
    std::optional<int64_t>* newest = nullptr);

// The device's thermal model, fitted from the default window. Returns the model (identified or
// not, with its reason) or the storage problem.
std::variant<ThermalModel, Problem> device_thermal_model(ServiceContext& context,
                                                         const std::string& device_id);

// When a calibration counts as stale: older than max_age_s, or recorded at a temperature too far
// from the one the client records at. Both unset: nothing is stale.
struct Staleness {
  std::optional<double> max_age_s;
  std::optional<double> temperature_c;
};

// The staleness settings of a request: ?max_age= (seconds, > 0; default `default_max_age_s`) and
// ?temperature_c=. Returns them, or the 400 invalid-parameter problem.
std::variant<Staleness, Problem> read_staleness(const Query& query,
                                                std::optional<double> default_max_age_s);

// Whether a device's current calibration may be used now: it exists and is not stale.
//   takes: its row and its stored document read back (read_stored_document), both nullptr when
//          the device has no accepted calibration.
//   returns: nullopt when ready, else the reason ("no accepted calibration", "stale: …").
std::optional<std::string> not_ready_reason(const storage::CalibrationRow* current,
                                            const Calibration* calibration,
                                            const Staleness& staleness);

// The drift verdict of a new calibration: analyse_drift over `history` (the device's newest
// kDefaultWindowCalibrations − 1 accepted calibrations, read before the insert) with the new
// calibration added in time order — the verdict GET …/drift gives once the upload is stored,
// staleness aside (exactly, unless the new calibration is back-dated before the whole window).
// `previous_batch_id` is the device's current calibration before the upload (reported as
// against_batch_id). nullopt for a refused fit: its numbers say nothing about drift.
std::optional<wire::UploadDrift> upload_drift(std::span<const DriftPoint> history,
                                              std::optional<int64_t> previous_batch_id,
                                              const Calibration& fitted, int64_t recorded_at_us,
                                              std::optional<double> temperature_c);

}  // namespace magcal::api::drift
