// magcal/wire.hpp — the wire formats shared by the server (api/) and the client (cli/):
// the calibration JSON document, sample parsers (JSON and CSV) and RFC 3339 times. Every other
// response body is in magcal/wire/responses.hpp.
//
// Library `magcal_json`: depends on fit/'s public header and nlohmann-json only — no httplib, no
// SQLite, no Eigen — so both api/ and cli/ translation units may include it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "magcal/fit.hpp"

namespace magcal::wire {

// ---- calibration document (see docs/api-contract.md) -------------------------------------
nlohmann::json to_json(const Calibration& calibration);
// Reads a document written by to_json (or by a client by hand: only model, unit, offset,
// soft_iron and field_strength are required). nullopt + *error on a malformed document.
std::optional<Calibration> calibration_from_json(const nlohmann::json& doc, std::string* error);

// ---- samples -----------------------------------------------------------------------------
struct ParseError {
  std::string type;    // problem slug, e.g. "malformed-body", "invalid-samples"
  std::string detail;  // human, names the line / index
};

// JSON array of [x, y, z] arrays of numbers. Non-finite or non-number → invalid-samples.
std::variant<std::vector<Vec3>, ParseError> samples_from_json(const nlohmann::json& array);

// CSV: one `x,y,z` per line; optional header line (any non-numeric first line with 3 fields);
// blank lines and CR line ends tolerated; separators ',' ';' tab or spaces. Numbers parsed with
// std::from_chars (locale-independent, round-trip exact). `max_rows` bounds memory.
std::variant<std::vector<Vec3>, ParseError> samples_from_csv(std::string_view text,
                                                             std::size_t max_rows = SIZE_MAX);

// Renders samples so that parsing them back gives the identical doubles (shortest round-trip).
std::string samples_to_csv(const std::vector<Vec3>& samples);

// ---- time --------------------------------------------------------------------------------
// RFC 3339 date-time ("2026-12-14T03:00:00Z", "…T03:00:00.123456+01:00") → µs since epoch UTC.
std::optional<int64_t> parse_rfc3339(std::string_view text);
// µs since epoch → "2026-12-14T03:00:00.123456Z" (fraction omitted when zero).
std::string format_rfc3339(int64_t micros);

// ---- identifiers -------------------------------------------------------------------------
// Device and suit ids: 1–64 characters of [A-Za-z0-9._:-].
bool valid_id(std::string_view id);

}  // namespace magcal::wire
