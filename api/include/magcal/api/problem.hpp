// magcal/api/problem.hpp — RFC 9457 problem details: the one shape of every error magcald sends.
//
// A Problem is a status value that handlers return instead of throwing. Its `slug` is the stable
// part (the suffix of `type`, listed in docs/api-contract.md); `detail` is for humans and must
// never carry internals (SQLite messages, file paths, exception text) — the mapping functions
// below are the only places that turn fit/ and storage/ failures into client-visible words.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "magcal/fit.hpp"
#include "magcal/storage.hpp"
#include "magcal/thermal.hpp"
#include "magcal/wire/csv.hpp"

namespace magcal::api {

inline constexpr std::string_view kProblemTypeBase = "https://magcald.dev/problems/";

struct Problem {
  int status = 500;
  std::string slug = "internal";
  std::string detail;
};

// Title for a slug ("invalid-samples" → "Invalid samples"); the generic reason phrase otherwise.
std::string problem_title(std::string_view slug);

// The problem+json body. Takes the problem, the request path (`instance`) and the request id;
// returns compact JSON text. Never fails.
std::string render_problem(const Problem& problem, std::string_view instance,
                           std::string_view request_id);

// Default problem for a bare HTTP status (used by the error handler when a response has no body:
// httplib's own 400/404/413/… and statuses set without a body).
Problem problem_for_status(int status);

// A fit that could not run at all → 422 (`too-few-samples` or `invalid-samples`), or 400
// `invalid-parameter` for a bad option. The detail is fit/'s human text (it names the sample).
Problem problem_from_fit_error(const FitError& error);

// A sample body the wire parsers refused → 400 malformed-body, 422 invalid-samples or 413
// payload-too-large, with the parser's detail (it names the line or the sample).
Problem problem_from_parse_error(const wire::ParseError& error);

// A storage failure → problem. read_only / busy / io_error / corrupt / too_new / shutting_down →
// 503 `unavailable` with a fixed sentence (storage's message may contain paths: never sent);
// not_found → 404 `what_missing` slug; invalid → 400 invalid-parameter; conflict → 409.
Problem problem_from_storage(const storage::Status& status,
                             std::string_view not_found_slug = "not-found",
                             std::string_view not_found_detail = "not found");

// A compensation to ?temperature_c= that the thermal model refused → 422 with the model's reason:
// `no-thermal-model` (none identified: never silently the plain offset), `temperature-out-of-range`
// (beyond range_c plus its margin), `no-calibration-temperature` (the selected calibration has
// none to compensate from), `thermal-unit-mismatch` (counts against a physical model or the
// reverse); a non-finite temperature → 400 invalid-parameter. The detail starts with the device.
Problem problem_from_thermal_refusal(const ThermalRefusal& refusal, std::string_view device_id);

// True for the storage codes that count as database errors in /metrics (not client mistakes).
bool is_database_error(storage::StatusCode code);

}  // namespace magcal::api
