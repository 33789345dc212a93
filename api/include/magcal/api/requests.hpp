// magcal/api/requests.hpp — turning request bodies and query strings into typed inputs.
//
// No HTTP library here: the functions take the Content-Type value, the body text and the query
// parameters, and return either the parsed input or the Problem to send. That keeps every
// client-mistake decision (400 vs 413 vs 415 vs 422) in one testable place.
//
// Body forms (docs/api-contract.md):
//   application/json  {"samples": [[x,y,z]...], "accel"?: [[ax,ay,az]...], "unit"?, "model"?,
//                      "reference_field"?, "accel_convention"?, "recorded_at"?,
//                      "temperature_c"?, "meta"?}
//   text/csv          x,y,z lines, or mx,my,mz,ax,ay,az lines after that header (the one CSV
//                     grammar, magcal/wire/csv.hpp); unit, model, reference_field,
//                     accel_convention, recorded_at, temperature_c as query parameters (meta not
//                     available).
// Accelerometer samples are parallel to the magnetometer's: as many rows (else 422
// invalid-samples), each finite; accel_convention is specific_force (default) or gravity (else 400
// invalid-parameter).
// Unknown JSON fields are ignored (clients may be newer than the server).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "magcal/alignment.hpp"
#include "magcal/api/problem.hpp"
#include "magcal/fit.hpp"
#include "magcal/storage.hpp"

namespace magcal::api {

using Query = std::multimap<std::string, std::string>;  // same shape as httplib::Params

// Most samples one batch may carry. 200,000 samples is over half an hour at 100 Hz — far more than
// a calibration needs — and bounds the fit's memory and time per request (≈ 5 MB of doubles).
inline constexpr std::size_t kMaxSamplesPerBatch = 200'000;
// Deepest JSON nesting accepted (samples need 2; meta objects a few). Bounds the recursion of
// rendering `meta` back to text.
inline constexpr int kMaxJsonDepth = 32;
// The temperatures taken as plausible (°C): nothing is colder than absolute zero, and above
// 1000 °C the value is a unit mistake (no magnetometer works there).
inline constexpr double kMinTemperatureC = -273.15;
inline constexpr double kMaxTemperatureC = 1000.0;

// How far after the server's clock a recorded_at may lie (seconds): 24 h covers any device clock
// skew and time-zone mistake of a correctly set date; beyond it the upload is refused (422
// recorded-at-in-future) — a calibration recorded "in the future" would stay current until then.
inline constexpr int64_t kMaxRecordedAtAheadSeconds = 24 * 3600;

enum class BodyKind { json, csv };
// application/json (any parameters) → json; text/csv → csv; anything else → nullopt (415).
std::optional<BodyKind> body_kind(std::string_view content_type);

struct SampleInput {
  std::vector<Vec3> samples;
  // Empty (magnetometer only), or the accelerometer samples of the same instants as `samples`.
  std::vector<Vec3> accel;
  AccelConvention accel_convention = AccelConvention::specific_force;
  Unit unit = Unit::microtesla;
  Model model = Model::automatic;
  std::optional<double> reference_field;
  std::optional<int64_t> recorded_at_us;
  std::optional<double> temperature_c;
  std::string meta_json = "{}";
  BodyKind kind = BodyKind::json;
};

// Parses a JSON body into a document. Malformed text or nesting deeper than kMaxJsonDepth → 400
// malformed-body. Takes the body; returns the document or the problem.
std::variant<nlohmann::json, Problem> parse_json_body(std::string_view body);

// The fit/upload body. `batch_fields` also reads recorded_at, temperature_c and meta.
std::variant<SampleInput, Problem> parse_sample_body(BodyKind kind, std::string_view body,
                                                     const Query& query, bool batch_fields);
// The fast reader behind parse_sample_body's JSON form (see requests.cpp for the subset it takes).
// Takes a JSON body; returns the answer when the body is inside the subset — always the answer
// the exact path (parse_json_body, then sample_input_from_json with default SampleInput) gives
// for the same bytes — or nullopt when only the exact path may decide (every malformed body,
// and unusual valid ones). Cannot fail otherwise. Public for the differential test and benches.
std::optional<std::variant<SampleInput, Problem>> parse_json_sample_body_fast(std::string_view body,
                                                                              bool batch_fields);
// The same from an already parsed JSON object (suit uploads carry one per device); `defaults`
// supplies unit/model/recorded_at/temperature_c the object does not set.
std::variant<SampleInput, Problem> sample_input_from_json(const nlohmann::json& object,
                                                          bool batch_fields,
                                                          const SampleInput& defaults);

// Query helpers. Each returns nullopt when the parameter is absent, the Problem (400
// invalid-parameter) when present but malformed.
std::optional<std::string> query_value(const Query& query, std::string_view name);
std::variant<std::monostate, int64_t, Problem> query_time(const Query& query,
                                                          std::string_view name);
std::variant<std::monostate, double, Problem> query_number(const Query& query,
                                                           std::string_view name);
// ?temperature_c=: a number from kMinTemperatureC to kMaxTemperatureC, the one check every route
// that takes a temperature applies.
std::variant<std::monostate, double, Problem> query_temperature(const Query& query);
std::variant<std::monostate, int64_t, Problem> query_integer(const Query& query,
                                                             std::string_view name, int64_t min,
                                                             int64_t max);
// ?limit= of a paged list: 1..wire::kMaxPageSize, `default_limit` when absent.
std::variant<int, Problem> page_limit(const Query& query, int default_limit);

// Which calibration of a device a read asks for, and at which temperature it will be used:
// ?at=RFC3339 with ?policy=before|after|nearest (default before; policy needs at) selects by time,
// none selects the current one; ?temperature_c= asks for the offset compensated to that
// temperature (the device's thermal model, magcal/thermal.hpp). Shared by every route that hands
// out a calibration (GET …/calibration, the export formats) so they select alike.
struct CalibrationSelector {
  std::optional<int64_t> at_us;
  std::string policy_name = "before";  // as given (for the answer's `policy`)
  storage::TimePolicy policy = storage::TimePolicy::before;
  std::optional<double> temperature_c;
  // The current calibration as stored: the answer that may be cached per device.
  bool plain() const { return !at_us && !temperature_c; }
};
// Takes the query (check_query already refused undeclared parameters); returns the selector or
// the 400 invalid-parameter problem (bad time, policy without at, unknown policy, temperature not
// a finite number within ±kMaxAbsTemperatureC).
std::variant<CalibrationSelector, Problem> parse_calibration_selector(const Query& query);

// Strict decimal parse of a whole string (from_chars; no spaces, no trailing text).
std::optional<double> parse_number(std::string_view text);
std::optional<int64_t> parse_integer(std::string_view text);

// Content negotiation for a small set of offered media types, in preference order. Takes the
// Accept header (empty = anything); returns the index of the chosen type or nullopt (406).
std::optional<std::size_t> negotiate(std::string_view accept,
                                     const std::vector<std::string_view>& offered);

// If-None-Match: true when `etag` (quoted) is listed, or the header is "*". Weak comparison
// (RFC 9110 §13.1.2: W/ prefixes are ignored for If-None-Match).
bool etag_matches(std::string_view if_none_match, std::string_view etag);

// A strong ETag for a representation: quoted 64-bit FNV-1a hash of its bytes.
std::string strong_etag(std::string_view body);

}  // namespace magcal::api
