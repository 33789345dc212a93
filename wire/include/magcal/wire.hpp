// magcal/wire.hpp — the wire formats shared by the server (api/) and the client (cli/):
// the calibration JSON document, sample parsers (JSON and CSV) and RFC 3339 times. Every other
// response body is in magcal/wire/responses.hpp.
//
// Library `magcal_wire`: depends on fit/'s public header and nlohmann-json only — no httplib, no
// SQLite, no Eigen — so both api/ and cli/ translation units may include it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "magcal/alignment.hpp"
#include "magcal/fit.hpp"
#include "magcal/wire/csv.hpp"

namespace magcal::wire {

// ---- calibration document (see docs/api-contract.md) -------------------------------------
nlohmann::json to_json(const Calibration& calibration);
// Reads a document written by to_json (or by a client by hand: only model, unit, offset,
// soft_iron and field_strength are required). nullopt + *error on a malformed document.
std::optional<Calibration> calibration_from_json(const nlohmann::json& doc, std::string* error);
// The document of a batch that carried accelerometer samples: to_json(calibration) with its
// `alignment` block (docs/alignment.md names every field); without an alignment, to_json(c).
nlohmann::json to_json(const Calibration& calibration, const std::optional<Alignment>& alignment);
// The `alignment` block alone.
nlohmann::json to_json(const Alignment& alignment);
// Reads a block to_json(Alignment) wrote back into the typed value: true with *out filled, or
// false with *error naming the member that is missing or of the wrong type. Numbers written as
// null (non-finite) read back as NaN; `accel` absent means not requested.
bool from_json(const nlohmann::json& doc, Alignment* out, std::string* error);
// The `alignment` member of a calibration document (docs/api-contract.md): nullopt when the
// document has none (a magnetometer-only batch); false + *error when it is there but malformed.
bool alignment_of_document(const nlohmann::json& calibration_document,
                           std::optional<Alignment>* out, std::string* error);
// The figures of an alignment a series follows (history items, drift series points): the
// alignment block's fields of the same names (axis_map, identified, misalignment_deg,
// misalignment_std_deg, misalignment_angles_deg, misalignment_angles_std_deg, dip_deg,
// dip_std_deg, heading_std_deg).
nlohmann::json to_json(const AlignmentSummary& summary);
// Reads those figures from `holder`'s `alignment` member (a calibration document, a history item,
// a drift series point): unset when the member is absent or null; false + *error when it is not
// an object with axis_map, misalignment_deg, misalignment_std_deg, dip_deg and dip_std_deg.
bool read_alignment_summary(const nlohmann::json& holder, std::optional<AlignmentSummary>* out,
                            std::string* error);

// ---- samples -----------------------------------------------------------------------------
// (ParseError and its codes: magcal/wire/csv.hpp.)

// JSON array of [x, y, z] arrays of numbers. Not an array → malformed; a row that is not 3
// numbers, or a non-finite number → invalid_samples.
std::variant<std::vector<Vec3>, ParseError> samples_from_json(const nlohmann::json& array);
// The same for the accelerometer's "accel" array (messages name it); its length is the caller's
// rule (parallel to the samples).
std::variant<std::vector<Vec3>, ParseError> accel_from_json(const nlohmann::json& array);

// A recording: magnetometer samples and, when the source had them, the accelerometer samples of
// the same instants (empty, or exactly as many as `magnetometer`).
struct Recording {
  std::vector<Vec3> magnetometer;
  std::vector<Vec3> accel;
};
// A whole CSV text whose layout its first line declares (magcal/wire/csv.hpp "Layout"): x,y,z
// rows, or mx,my,mz,ax,ay,az rows after that header. More than `max_rows` rows → too_many_rows.
std::variant<Recording, ParseError> recording_from_csv(std::string_view text,
                                                       std::size_t max_rows = SIZE_MAX);

// A whole CSV text in the grammar of magcal/wire/csv.hpp (x,y,z rows, optional header line).
// More than `max_rows` rows → too_many_rows (the bound on memory).
std::variant<std::vector<Vec3>, ParseError> samples_from_csv(std::string_view text,
                                                             std::size_t max_rows = SIZE_MAX);

// Renders samples so that parsing them back gives the identical doubles (shortest round-trip).
std::string samples_to_csv(const std::vector<Vec3>& samples);
// The same for a recording: samples_to_csv without accelerometer samples, else the header
// mx,my,mz,ax,ay,az and 6 values a row (accel empty or parallel to magnetometer); read back by
// recording_from_csv.
std::string recording_to_csv(const std::vector<Vec3>& magnetometer, const std::vector<Vec3>& accel);

// ---- time --------------------------------------------------------------------------------
// RFC 3339 date-time ("2026-12-14T03:00:00Z", "…T03:00:00.123456+01:00") → µs since epoch UTC.
std::optional<int64_t> parse_rfc3339(std::string_view text);
// µs since epoch → "2026-12-14T03:00:00.123456Z" (fraction omitted when zero).
std::string format_rfc3339(int64_t micros);

// ---- identifiers -------------------------------------------------------------------------
// Device and suit ids: 1–64 characters of [A-Za-z0-9._:-], not all of them dots (".", "..", "..."
// would be changed by path normalisation on the way to the server).
bool valid_id(std::string_view id);

// ---- header text -------------------------------------------------------------------------
// A sentence carried in an HTTP header (the export routes' Magcal-Export-Lost): every byte outside
// printable ASCII, and '%' and ',', percent-encoded (UTF-8). ASCII sentences read as they are; a
// list of such headers joined with ", " (as fetch() joins them) still splits at ", "; JavaScript's
// decodeURIComponent (and httplib's client, which percent-decodes every header value) restores it.
std::string encode_header_text(std::string_view sentence);

}  // namespace magcal::wire
