// drift.hpp — what the drift analysis (fit/'s analyse_drift) says about stored calibrations, for
// the routes (private to api/src): the staleness settings of a request, a member's readiness, and
// the drift verdict of a new upload.
#pragma once

#include <optional>
#include <string>
#include <variant>

#include "magcal/api/problem.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/drift.hpp"
#include "magcal/storage.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::api::drift {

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

// Whether a device's current calibration (absent: none accepted) may be used now: it exists, its
// stored document reads back, and it is not stale. Returns nullopt when ready, else the reason
// ("no accepted calibration", "stale: …").
std::optional<std::string> not_ready_reason(const std::optional<storage::CalibrationRow>& current,
                                            const Staleness& staleness);

// The drift verdict of a new calibration against the device's current one (`previous`, may be
// absent). nullopt for a refused fit: its numbers say nothing about drift.
std::optional<wire::UploadDrift> upload_drift(
    const std::optional<storage::CalibrationRow>& previous, const Calibration& fitted,
    int64_t recorded_at_us, std::optional<double> temperature_c);

}  // namespace magcal::api::drift
