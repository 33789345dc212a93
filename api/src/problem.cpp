// problem.cpp — RFC 9457 bodies and the mapping of fit/ and storage/ failures onto them.
#include "magcal/api/problem.hpp"

#include <nlohmann/json.hpp>

#include "magcal/wire/responses.hpp"

namespace magcal::api {
namespace {

struct SlugTitle {
  std::string_view slug;
  std::string_view title;
};
constexpr SlugTitle kTitles[] = {
    {"malformed-body", "Malformed body"},
    {"uri-too-long", "URI too long"},
    {"invalid-device-id", "Invalid device id"},
    {"invalid-parameter", "Invalid parameter"},
    {"unknown-parameter", "Unknown parameter"},
    {"invalid-samples", "Invalid samples"},
    {"too-few-samples", "Too few samples"},
    {"unknown-unit", "Unknown unit"},
    {"unknown-model", "Unknown model"},
    {"payload-too-large", "Payload too large"},
    {"unsupported-media-type", "Unsupported media type"},
    {"length-required", "Length required"},
    {"unsupported-encoding", "Unsupported encoding"},
    {"not-found", "Not found"},
    {"no-calibration", "No calibration"},
    {"unknown-device", "Unknown device"},
    {"recorded-at-in-future", "Recorded in the future"},
    {"no-thermal-model", "No thermal model"},
    {"temperature-out-of-range", "Temperature out of range"},
    {"no-calibration-temperature", "No calibration temperature"},
    {"thermal-unit-mismatch", "Thermal unit mismatch"},
    {"method-not-allowed", "Method not allowed"},
    {"not-acceptable", "Not acceptable"},
    {"conflict", "Conflict"},
    {"unauthorized", "Unauthorized"},
    {"invalid-authorization", "Invalid authorization"},
    {"forbidden", "Forbidden"},
    {"unavailable", "Service unavailable"},
    {"internal", "Internal error"},
    // The exporter's codes (magcal/export.hpp) and the suit export's own.
    {"unknown-target", "Unknown export target"},
    {"invalid-option", "Invalid export option"},
    {"instance-out-of-range", "Compass instance out of range"},
    {"counts-per-ut-required", "counts_per_ut required"},
    {"invalid-calibration", "Calibration cannot be exported"},
    {"refused-calibration", "Calibration was refused"},
    {"invalid-alignment", "Invalid alignment"},
    {"alignment-not-representable", "Alignment not representable"},
    {"value-out-of-range", "Value out of the target's range"},
    {"members-without-calibration", "Suit members without calibration"},
    // An export in the IMU frame (frame=imu; magcal/alignment.hpp imu_frame_problem).
    {"no-alignment", "No alignment with the accelerometer"},
    {"alignment-not-identified", "Alignment not identified"},
    {"members-without-alignment", "Suit members without a usable alignment"},
};

}  // namespace

std::string problem_title(std::string_view slug) {
  for (const SlugTitle& t : kTitles)
    if (t.slug == slug) return std::string(t.title);
  return "Error";
}

std::string render_problem(const Problem& problem, std::string_view instance,
                           std::string_view request_id) {
  const wire::ProblemBody body{std::string(kProblemTypeBase) + problem.slug,
                               problem_title(problem.slug),
                               problem.status,
                               problem.detail,
                               std::string(instance),
                               std::string(request_id)};
  // Replace invalid UTF-8 (a detail may quote a client's bytes) instead of throwing.
  return wire::to_json(body).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

Problem problem_from_thermal_refusal(const ThermalRefusal& refusal, std::string_view device_id) {
  const std::string detail = "device '" + std::string(device_id) + "': " + refusal.reason;
  switch (refusal.code) {
    case ThermalRefusalCode::not_identified: return {422, "no-thermal-model", detail};
    case ThermalRefusalCode::outside_range: return {422, "temperature-out-of-range", detail};
    case ThermalRefusalCode::no_temperature: return {422, "no-calibration-temperature", detail};
    case ThermalRefusalCode::unit_mismatch: return {422, "thermal-unit-mismatch", detail};
    case ThermalRefusalCode::invalid_temperature: return {400, "invalid-parameter", detail};
  }
  return {422, "no-thermal-model", detail};
}

Problem problem_for_status(int status) {
  switch (status) {
    case 400: return {400, "malformed-body", "the request could not be parsed"};
    case 401: return {401, "unauthorized", "credentials are missing or not valid"};
    case 403: return {403, "forbidden", "this token may not do that"};
    case 404: return {404, "not-found", "no such resource"};
    case 405: return {405, "method-not-allowed", "method not allowed on this resource"};
    case 406: return {406, "not-acceptable", "no acceptable representation"};
    case 411: return {411, "length-required", "a request body needs a Content-Length"};
    case 413: return {413, "payload-too-large", "the request body is too large"};
    case 414: return {414, "uri-too-long", "the request URI (path and query) is too long"};
    case 415: return {415, "unsupported-media-type", "unsupported Content-Type"};
    case 416: return {416, "invalid-parameter", "range not satisfiable"};
    case 503: return {503, "unavailable", "the service is unavailable"};
    default:
      if (status >= 400 && status < 500)
        return {status, "malformed-body", "the request was refused"};
      return {status >= 500 ? status : 500, "internal", "internal error"};
  }
}

Problem problem_from_fit_error(const FitError& error) {
  switch (error.code) {
    case FitErrorCode::too_few_samples: return {422, "too-few-samples", error.detail};
    case FitErrorCode::non_finite: return {422, "invalid-samples", error.detail};
    case FitErrorCode::degenerate_samples: return {422, "invalid-samples", error.detail};
    case FitErrorCode::invalid_option: return {400, "invalid-parameter", error.detail};
  }
  return {422, "invalid-samples", error.detail};
}

Problem problem_from_parse_error(const wire::ParseError& error) {
  switch (error.code) {
    case wire::ParseErrorCode::malformed: return {400, "malformed-body", error.detail};
    case wire::ParseErrorCode::invalid_samples: return {422, "invalid-samples", error.detail};
    case wire::ParseErrorCode::too_many_rows: return {413, "payload-too-large", error.detail};
  }
  return {400, "malformed-body", error.detail};
}

bool is_database_error(storage::StatusCode code) {
  using storage::StatusCode;
  return code == StatusCode::read_only || code == StatusCode::busy || code == StatusCode::corrupt ||
         code == StatusCode::too_new || code == StatusCode::io_error;
}

Problem problem_from_storage(const storage::Status& status, std::string_view not_found_slug,
                             std::string_view not_found_detail) {
  using storage::StatusCode;
  switch (status.code) {
    case StatusCode::ok: return {500, "internal", "internal error"};
    case StatusCode::not_found:
      return {404, std::string(not_found_slug), std::string(not_found_detail)};
    case StatusCode::invalid:
      return {400, "invalid-parameter",
              "a parameter was rejected (e.g. a stale or malformed cursor)"};
    case StatusCode::conflict: return {409, "conflict", "the request conflicts with stored data"};
    case StatusCode::read_only:
      return {503, "unavailable", "the database is not writable at the moment; retry later"};
    case StatusCode::busy: return {503, "unavailable", "the database is busy; retry later"};
    case StatusCode::shutting_down: return {503, "unavailable", "the service is shutting down"};
    case StatusCode::corrupt:
    case StatusCode::too_new:
    case StatusCode::io_error:
      return {503, "unavailable", "the database is unavailable; retry later"};
  }
  return {503, "unavailable", "the database is unavailable; retry later"};
}

}  // namespace magcal::api
