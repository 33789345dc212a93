// wire.cpp — the calibration JSON document, the sample parsers and RFC 3339 times.
//
// The codec is the single place where the wire shape of a calibration lives (docs/api-contract.md):
// the server renders with it, the CLI and tests read with it. Three properties matter:
//
//   1. Round trips are exact. Doubles are written by nlohmann-json (shortest representation that
//      parses back to the same double) and by std::to_chars for CSV; they are read by the JSON
//      parser and std::from_chars (locale-independent, correctly rounded). A sample uploaded as
//      text comes back bit-identical.
//   2. Parsers are strict and bounded. A malformed line is named in the error, non-finite numbers
//      are refused (CSV can spell "nan"/"inf"; JSON cannot, but 1e999 overflows to inf), and the
//      CSV reader stops at `max_rows` instead of growing without limit.
//   3. Errors are values (ParseError, nullopt + message), never exceptions: every nlohmann access
//      below is preceded by a type check, so a hostile document cannot throw out of the codec.
//
// Times: RFC 3339 date-time, "YYYY-MM-DDTHH:MM:SS[.frac](Z|±HH:MM)". Lowercase 't'/'z' are
// accepted (RFC 3339 §5.6 note); anything else — missing offset, single-digit fields, out-of-range
// fields, trailing text — is refused. Fractions are kept to microseconds (digits beyond the sixth
// are truncated: storage keeps integer µs).
#include "magcal/wire.hpp"

#include "magcal/wire/responses.hpp"

#include <algorithm>
#include <cassert>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>

#include "json_reader.hpp"

namespace magcal::wire {
namespace {

using nlohmann::json;

// ---- calibration writing -------------------------------------------------------------------

json vec_json(const Vec3& v) { return json::array({v[0], v[1], v[2]}); }

json mat_json(const Mat3& m) {
  return json::array({vec_json(m[0]), vec_json(m[1]), vec_json(m[2])});
}

// ---- calibration reading: every accessor checks the type first ------------------------------

// The field `key` of `doc`, or nullptr when it is absent or null.
const json* find_field(const json& doc, const char* key) {
  auto it = doc.find(key);
  return it == doc.end() || it->is_null() ? nullptr : &*it;
}

// What an absent field means: fine when optional, else an error naming it.
bool absent_field(const char* key, bool required, std::string* error) {
  if (required) *error = std::string("missing field '") + key + "'";
  return !required;
}

bool read_number(const json& doc, const char* key, double* out, bool required, std::string* error) {
  const json* it = find_field(doc, key);
  if (!it) return absent_field(key, required, error);
  if (!it->is_number()) {
    *error = std::string("field '") + key + "' must be a number";
    return false;
  }
  *out = it->get<double>();
  return true;
}

bool read_vec(const json& value, Vec3* out) {
  if (!value.is_array() || value.size() != 3) return false;
  for (std::size_t i = 0; i < 3; ++i) {
    if (!value[i].is_number()) return false;
    (*out)[i] = value[i].get<double>();
  }
  return true;
}

bool read_vec_field(const json& doc, const char* key, Vec3* out, bool required,
                    std::string* error) {
  const json* it = find_field(doc, key);
  if (!it) return absent_field(key, required, error);
  if (!read_vec(*it, out)) {
    *error = std::string("field '") + key + "' must be an array of 3 numbers";
    return false;
  }
  return true;
}

bool read_mat_field(const json& doc, const char* key, Mat3* out, bool required,
                    std::string* error) {
  const json* it = find_field(doc, key);
  if (!it) return absent_field(key, required, error);
  bool ok = it->is_array() && it->size() == 3;
  for (std::size_t r = 0; ok && r < 3; ++r) ok = read_vec((*it)[r], &(*out)[r]);
  if (!ok) *error = std::string("field '") + key + "' must be a 3x3 array of numbers";
  return ok;
}

template <class Int>
bool read_int_array(const json& doc, const char* key, std::vector<Int>* out, std::string* error) {
  const json* it = find_field(doc, key);
  if (!it) return true;
  if (!it->is_array()) {
    *error = std::string("field '") + key + "' must be an array of integers";
    return false;
  }
  out->clear();
  for (const json& v : *it) {
    if (!v.is_number_integer() || (std::is_unsigned_v<Int> && v.get<int64_t>() < 0)) {
      *error = std::string("field '") + key + "' must be an array of integers";
      return false;
    }
    out->push_back(v.get<Int>());
  }
  return true;
}

bool read_strings(const json& doc, const char* key, std::vector<std::string>* out,
                  std::string* error) {
  const json* it = find_field(doc, key);
  if (!it) return true;
  if (!it->is_array()) {
    *error = std::string("field '") + key + "' must be an array of strings";
    return false;
  }
  out->clear();
  for (const json& v : *it) {
    if (!v.is_string()) {
      *error = std::string("field '") + key + "' must be an array of strings";
      return false;
    }
    out->push_back(v.get<std::string>());
  }
  return true;
}

bool read_bool(const json& doc, const char* key, bool* out, std::string* error) {
  const json* it = find_field(doc, key);
  if (!it) return true;
  if (!it->is_boolean()) {
    *error = std::string("field '") + key + "' must be a boolean";
    return false;
  }
  *out = it->get<bool>();
  return true;
}

bool read_model(const json& doc, const char* key, Model* out, bool required, std::string* error) {
  const json* it = find_field(doc, key);
  if (!it) return absent_field(key, required, error);
  std::optional<Model> m =
      it->is_string() ? parse_model(it->get_ref<const std::string&>()) : std::nullopt;
  if (!m) {
    *error = std::string("field '") + key + "' must be one of auto, offset, diagonal, full";
    return false;
  }
  *out = *m;
  return true;
}

bool read_uncertainty(const json& doc, Uncertainty* out, std::string* error) {
  const json* it = find_field(doc, "uncertainty");
  if (!it) return true;
  if (!it->is_object()) {
    *error = "field 'uncertainty' must be an object";
    return false;
  }
  return read_vec_field(*it, "offset_std", &out->offset_std, false, error) &&
         read_vec_field(*it, "radii_std", &out->radii_std, false, error) &&
         read_number(*it, "field_std", &out->field_std, false, error) &&
         read_mat_field(*it, "offset_cov", &out->offset_cov, false, error);
}

bool read_coverage(const json& doc, Coverage* out, std::string* error) {
  const json* it = find_field(doc, "coverage");
  if (!it) return true;
  if (!it->is_object()) {
    *error = "field 'coverage' must be an object";
    return false;
  }
  double cells = 0.0;
  if (!read_number(*it, "fraction", &out->fraction, false, error) ||
      !read_number(*it, "cells", &cells, false, error) ||
      !read_int_array(*it, "empty_cells", &out->empty_cells, error) ||
      !read_int_array(*it, "cell_counts", &out->cell_counts, error) ||
      !read_vec_field(*it, "direction_eigenvalues", &out->direction_eigenvalues, false, error)) {
    return false;
  }
  // Range-check before the cast: a double outside int's range is undefined behaviour.
  if (!(cells >= 0.0 && cells <= 1e6)) {
    *error = "field 'coverage.cells' out of range";
    return false;
  }
  out->cell_count = static_cast<int>(cells);
  return true;
}

bool read_reasons(const json& doc, std::vector<Reason>* out, std::string* error) {
  std::vector<std::string> names;
  if (!read_strings(doc, "reasons", &names, error)) return false;
  out->clear();
  for (const std::string& name : names) {
    std::optional<Reason> r = parse_reason(name);
    if (!r) {
      *error = "unknown reason '" + name + "'";
      return false;
    }
    out->push_back(*r);
  }
  return true;
}

const char* axis_name(std::size_t i) { return i == 0 ? "x" : i == 1 ? "y" : "z"; }

// ---- time ------------------------------------------------------------------------------------

constexpr int64_t kMicrosPerSecond = 1'000'000;
constexpr int64_t kSecondsPerDay = 86'400;

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
int64_t days_from_civil(int64_t y, unsigned m, unsigned d) {
  y -= m <= 2;
  const int64_t era = (y >= 0 ? y : y - 399) / 400;
  const unsigned yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<int64_t>(doe) - 719468;
}

void civil_from_days(int64_t z, int64_t* y, unsigned* m, unsigned* d) {
  z += 719468;
  const int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const unsigned doe = static_cast<unsigned>(z - era * 146097);
  const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const unsigned mp = (5 * doy + 2) / 153;
  *d = doy - (153 * mp + 2) / 5 + 1;
  *m = mp < 10 ? mp + 3 : mp - 9;
  *y = static_cast<int64_t>(yoe) + era * 400 + (*m <= 2);
}

bool is_leap(int64_t y) { return (y % 4 == 0 && y % 100 != 0) || y % 400 == 0; }

unsigned days_in_month(int64_t y, unsigned m) {
  static constexpr unsigned kDays[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  return m == 2 && is_leap(y) ? 29 : kDays[m - 1];
}

// Reads exactly `n` decimal digits at text[*pos].
bool digits(std::string_view text, std::size_t* pos, std::size_t n, int* out) {
  if (*pos + n > text.size()) return false;
  int v = 0;
  for (std::size_t i = 0; i < n; ++i) {
    char c = text[*pos + i];
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  *pos += n;
  *out = v;
  return true;
}

bool expect(std::string_view text, std::size_t* pos, char a, char b = '\0') {
  if (*pos >= text.size()) return false;
  char c = text[*pos];
  if (c != a && (b == '\0' || c != b)) return false;
  ++*pos;
  return true;
}

}  // namespace

// ---- calibration document --------------------------------------------------------------------

nlohmann::json to_json(const Calibration& c) {
  json doc = json::object();
  doc["model"] = std::string(to_string(c.model));
  doc["requested_model"] = std::string(to_string(c.requested_model));
  doc["model_reason"] = c.model_reason;
  doc["unit"] = std::string(to_string(c.unit));
  doc["offset"] = vec_json(c.offset);
  doc["soft_iron"] = mat_json(c.soft_iron);
  doc["field_strength"] = c.field_strength;
  doc["radii"] = vec_json(c.radii);
  doc["axes"] = mat_json(c.axes);
  doc["rmse"] = c.rmse;
  doc["rmse_pct"] = c.rmse_pct;
  doc["uncertainty"] = {{"offset_std", vec_json(c.uncertainty.offset_std)},
                        {"radii_std", vec_json(c.uncertainty.radii_std)},
                        {"field_std", c.uncertainty.field_std},
                        {"offset_cov", mat_json(c.uncertainty.offset_cov)}};
  doc["coverage"] = {{"fraction", c.coverage.fraction},
                     {"cells", c.coverage.cell_count},
                     {"empty_cells", c.coverage.empty_cells},
                     {"cell_counts", c.coverage.cell_counts},
                     {"direction_eigenvalues", vec_json(c.coverage.direction_eigenvalues)}};
  doc["samples"] = c.samples;
  doc["samples_used"] = c.samples_used;
  doc["outliers"] = c.outliers;
  doc["iterations"] = c.iterations;
  doc["converged"] = c.converged;
  doc["accepted"] = c.accepted;
  doc["reasons"] = to_json(c.reasons);
  doc["notes"] = c.notes;
  return doc;
}

std::optional<Calibration> calibration_from_json(const nlohmann::json& doc, std::string* error) {
  std::string scratch;
  if (error == nullptr) error = &scratch;
  if (!doc.is_object()) {
    *error = "calibration must be a JSON object";
    return std::nullopt;
  }
  Calibration c;
  auto unit_it = doc.find("unit");
  std::optional<Unit> unit;
  if (unit_it != doc.end() && unit_it->is_string())
    unit = parse_unit(unit_it->get_ref<const std::string&>());
  if (!unit) {
    *error = "field 'unit' must be one of uT, nT, mG, G, counts";
    return std::nullopt;
  }
  c.unit = *unit;
  auto reason_it = doc.find("model_reason");
  if (reason_it != doc.end() && reason_it->is_string())
    c.model_reason = reason_it->get<std::string>();
  double samples = 0, samples_used = 0, iterations = 0;
  const bool ok =
      read_model(doc, "model", &c.model, true, error) &&
      (c.model != Model::automatic ||
       (*error = "field 'model' must be offset, diagonal or full", false)) &&
      read_model(doc, "requested_model", &c.requested_model, false, error) &&
      read_vec_field(doc, "offset", &c.offset, true, error) &&
      read_mat_field(doc, "soft_iron", &c.soft_iron, true, error) &&
      read_number(doc, "field_strength", &c.field_strength, true, error) &&
      read_vec_field(doc, "radii", &c.radii, false, error) &&
      read_mat_field(doc, "axes", &c.axes, false, error) &&
      read_number(doc, "rmse", &c.rmse, false, error) &&
      read_number(doc, "rmse_pct", &c.rmse_pct, false, error) &&
      read_uncertainty(doc, &c.uncertainty, error) && read_coverage(doc, &c.coverage, error) &&
      read_number(doc, "samples", &samples, false, error) &&
      read_number(doc, "samples_used", &samples_used, false, error) &&
      read_int_array(doc, "outliers", &c.outliers, error) &&
      read_number(doc, "iterations", &iterations, false, error) &&
      read_bool(doc, "converged", &c.converged, error) &&
      read_bool(doc, "accepted", &c.accepted, error) && read_reasons(doc, &c.reasons, error) &&
      read_strings(doc, "notes", &c.notes, error) &&
      read_alignment_summary(doc, &c.alignment_summary, error);
  if (!ok) return std::nullopt;
  if (samples < 0 || samples_used < 0) {
    *error = "sample counts must not be negative";
    return std::nullopt;
  }
  c.samples = static_cast<std::size_t>(samples);
  c.samples_used = static_cast<std::size_t>(samples_used);
  c.iterations = static_cast<int>(iterations);
  return c;
}

bool read_alignment_summary(const json& doc, std::optional<AlignmentSummary>* out,
                            std::string* error) {
  const json* it = find_field(doc, "alignment");
  out->reset();
  if (!it || it->is_null()) return true;
  if (!it->is_object()) {
    *error = "field 'alignment' must be an object";
    return false;
  }
  AlignmentSummary a;
  const json* map = find_field(*it, "axis_map");
  if (!map || !map->is_string()) {
    *error = "field 'alignment.axis_map' must be a string";
    return false;
  }
  a.axis_map = map->get<std::string>();
  if (!(read_bool(*it, "identified", &a.identified, error) &&
        read_number(*it, "misalignment_deg", &a.misalignment_deg, true, error) &&
        read_number(*it, "misalignment_std_deg", &a.misalignment_std_deg, true, error) &&
        read_vec_field(*it, "misalignment_angles_deg", &a.misalignment_angles_deg, false, error) &&
        read_vec_field(*it, "misalignment_angles_std_deg", &a.misalignment_angles_std_deg, false,
                       error) &&
        read_number(*it, "dip_deg", &a.dip_deg, true, error) &&
        read_number(*it, "dip_std_deg", &a.dip_std_deg, true, error) &&
        read_number(*it, "heading_std_deg", &a.heading_std_deg, false, error)))
    return false;
  *out = std::move(a);
  return true;
}

nlohmann::json to_json(const AlignmentSummary& a) {
  return {{"axis_map", a.axis_map},
          {"identified", a.identified},
          {"misalignment_deg", a.misalignment_deg},
          {"misalignment_std_deg", a.misalignment_std_deg},
          {"misalignment_angles_deg", vec_json(a.misalignment_angles_deg)},
          {"misalignment_angles_std_deg", vec_json(a.misalignment_angles_std_deg)},
          {"dip_deg", a.dip_deg},
          {"dip_std_deg", a.dip_std_deg},
          {"heading_std_deg", a.heading_std_deg}};
}

nlohmann::json to_json(const Alignment& a) {
  json reasons = json::array();
  for (Reason r : a.reasons) reasons.push_back(std::string(to_string(r)));
  // Per-sample dip residuals: null for the samples that are not quasi-static (NaN is not JSON).
  json dip_residuals = json::array();
  for (double r : a.dip_residuals_deg) dip_residuals.push_back(std::isfinite(r) ? json(r) : json());
  json doc = {{"matrix", mat_json(a.matrix)},
              {"axis_map", a.axis_map},
              {"axis_map_matrix", mat_json(a.axis_map_matrix)},
              {"handedness", std::string(to_string(a.handedness))},
              {"misalignment_deg", a.misalignment_deg},
              {"misalignment_std_deg", a.misalignment_std_deg},
              {"misalignment_angles_deg", vec_json(a.misalignment_angles_deg)},
              {"misalignment_angles_std_deg", vec_json(a.misalignment_angles_std_deg)},
              {"dip_deg", a.dip_deg},
              {"dip_std_deg", a.dip_std_deg},
              {"dip_residual_deg", a.dip_residual_deg},
              {"axis_map_dip_residual_deg", a.axis_map_dip_residual_deg},
              {"heading_std_deg", a.heading_std_deg},
              {"heading_std_alignment_deg", a.heading_std_alignment_deg},
              {"heading_std_magnetometer_deg", a.heading_std_magnetometer_deg},
              {"samples", a.samples},
              {"static_samples", a.static_samples},
              {"samples_used", a.samples_used},
              {"rejected", a.rejected},
              {"dip_residuals_deg", std::move(dip_residuals)},
              {"map_contrast", a.map_contrast},
              {"rotation_spread_deg", a.rotation_spread_deg},
              {"identified", a.identified},
              {"reasons", std::move(reasons)},
              {"notes", a.notes}};
  if (a.accel.requested) {
    doc["accel"] = {{"fitted", a.accel.fitted},
                    {"why_not", a.accel.why_not},
                    {"offset", vec_json(a.accel.offset)},
                    {"scale", vec_json(a.accel.scale)},
                    {"gravity", a.accel.gravity},
                    {"offset_std", vec_json(a.accel.offset_std)},
                    {"scale_std", vec_json(a.accel.scale_std)},
                    {"rmse_pct", a.accel.rmse_pct},
                    {"samples_used", a.accel.samples_used}};
  }
  return doc;
}

namespace {

// A count written by to_json (samples, static_samples, …): an integer ≥ 0.
void read_count(detail::ObjectReader& r, const char* key, std::size_t* out) {
  int64_t value = 0;
  r.integer(key, &value);
  if (r.ok() && value < 0) r.fail(std::string("'") + key + "' must not be negative");
  *out = static_cast<std::size_t>(std::max<int64_t>(value, 0));
}

bool accel_calibration_from_json(const json& doc, AccelCalibration* out, std::string* error) {
  detail::ObjectReader r(doc, error);
  out->requested = true;
  r.boolean("fitted", &out->fitted);
  r.string("why_not", &out->why_not);
  r.vec3("offset", &out->offset);
  r.vec3("scale", &out->scale);
  r.number_or_nan("gravity", &out->gravity);
  r.vec3("offset_std", &out->offset_std);
  r.vec3("scale_std", &out->scale_std);
  r.number_or_nan("rmse_pct", &out->rmse_pct);
  read_count(r, "samples_used", &out->samples_used);
  return r.ok();
}

}  // namespace

bool from_json(const nlohmann::json& doc, Alignment* out, std::string* error) {
  assert(out != nullptr && error != nullptr);
  detail::ObjectReader r(doc, error);
  r.mat3("matrix", &out->matrix);
  r.string("axis_map", &out->axis_map);
  r.mat3("axis_map_matrix", &out->axis_map_matrix);
  std::string handedness;
  r.string("handedness", &handedness);
  if (r.ok()) {
    if (auto h = parse_handedness(handedness))
      out->handedness = *h;
    else
      r.fail("'handedness' must be right or left");
  }
  r.number_or_nan("misalignment_deg", &out->misalignment_deg);
  r.number_or_nan("misalignment_std_deg", &out->misalignment_std_deg);
  r.vec3("misalignment_angles_deg", &out->misalignment_angles_deg);
  r.vec3("misalignment_angles_std_deg", &out->misalignment_angles_std_deg);
  r.number_or_nan("dip_deg", &out->dip_deg);
  r.number_or_nan("dip_std_deg", &out->dip_std_deg);
  r.number_or_nan("dip_residual_deg", &out->dip_residual_deg);
  r.number_or_nan("axis_map_dip_residual_deg", &out->axis_map_dip_residual_deg);
  r.number_or_nan("heading_std_deg", &out->heading_std_deg);
  r.number_or_nan("heading_std_alignment_deg", &out->heading_std_alignment_deg);
  r.number_or_nan("heading_std_magnetometer_deg", &out->heading_std_magnetometer_deg);
  read_count(r, "samples", &out->samples);
  read_count(r, "static_samples", &out->static_samples);
  read_count(r, "samples_used", &out->samples_used);
  r.number_or_nan("map_contrast", &out->map_contrast);
  r.number_or_nan("rotation_spread_deg", &out->rotation_spread_deg);
  r.boolean("identified", &out->identified);
  r.strings("notes", &out->notes);
  if (!r.ok()) return false;
  // The arrays without an ObjectReader accessor: rejected indices, per-sample residuals (null for
  // a sample that is not quasi-static), reasons by wire name.
  if (!read_int_array(doc, "rejected", &out->rejected, error)) return false;
  out->dip_residuals_deg.clear();
  if (const json* residuals = find_field(doc, "dip_residuals_deg")) {
    if (!residuals->is_array()) {
      *error = "'dip_residuals_deg' must be an array of numbers or nulls";
      return false;
    }
    for (const json& v : *residuals) {
      if (!v.is_null() && !v.is_number()) {
        *error = "'dip_residuals_deg' must be an array of numbers or nulls";
        return false;
      }
      out->dip_residuals_deg.push_back(v.is_null() ? std::numeric_limits<double>::quiet_NaN()
                                                   : v.get<double>());
    }
  }
  if (!read_reasons(doc, &out->reasons, error)) return false;
  out->accel = AccelCalibration{};
  if (const json* accel = find_field(doc, "accel")) {
    std::string inner;
    if (!accel_calibration_from_json(*accel, &out->accel, &inner)) {
      *error = "'accel': " + inner;
      return false;
    }
  }
  return true;
}

bool alignment_of_document(const nlohmann::json& calibration_document,
                           std::optional<Alignment>* out, std::string* error) {
  assert(out != nullptr && error != nullptr);
  out->reset();
  if (!calibration_document.is_object()) return true;
  const json* block = find_field(calibration_document, "alignment");
  if (block == nullptr) return true;
  std::string inner;
  if (from_json(*block, &out->emplace(), &inner)) return true;
  out->reset();
  *error = "'alignment': " + inner;
  return false;
}

nlohmann::json to_json(const Calibration& calibration, const std::optional<Alignment>& alignment) {
  json doc = to_json(calibration);
  if (alignment) doc["alignment"] = to_json(*alignment);
  return doc;
}

// ---- samples ---------------------------------------------------------------------------------

namespace {

// An array of [x, y, z] rows called `what` in messages ("samples", "accel"); a row is "`row` i".
std::variant<std::vector<Vec3>, ParseError> vectors_from_json(const json& array,
                                                              std::string_view what,
                                                              std::string_view row_name) {
  if (!array.is_array())
    return ParseError{ParseErrorCode::malformed,
                      "'" + std::string(what) + "' must be an array of [x, y, z] arrays"};
  std::vector<Vec3> out;
  out.reserve(array.size());
  const std::string row_prefix = std::string(row_name) + " ";
  for (std::size_t i = 0; i < array.size(); ++i) {
    const json& row = array[i];
    if (!row.is_array() || row.size() != 3) {
      return ParseError{ParseErrorCode::invalid_samples,
                        row_prefix + std::to_string(i) + " is not an array of 3 numbers"};
    }
    Vec3 v{};
    for (std::size_t k = 0; k < 3; ++k) {
      if (!row[k].is_number()) {
        return ParseError{ParseErrorCode::invalid_samples,
                          row_prefix + std::to_string(i) + " has a non-number " + axis_name(k)};
      }
      v[k] = row[k].get<double>();
      if (!std::isfinite(v[k])) {
        return ParseError{ParseErrorCode::invalid_samples,
                          row_prefix + std::to_string(i) + " has a non-finite " + axis_name(k)};
      }
    }
    out.push_back(v);
  }
  return out;
}

}  // namespace

std::variant<std::vector<Vec3>, ParseError> samples_from_json(const nlohmann::json& array) {
  return vectors_from_json(array, "samples", "sample");
}

std::variant<std::vector<Vec3>, ParseError> accel_from_json(const nlohmann::json& array) {
  return vectors_from_json(array, "accel", "accel sample");
}

std::variant<Recording, ParseError> recording_from_csv(std::string_view text,
                                                       std::size_t max_rows) {
  Recording out;
  CsvRowReader reader = CsvRowReader::any_layout();
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    double v[CsvRowReader::kMaxColumns] = {};
    const CsvRowReader::Line line = reader.next(text.substr(pos, end - pos), v);
    pos = end + 1;
    if (line == CsvRowReader::Line::error) return reader.error();
    if (line != CsvRowReader::Line::row) continue;
    if (out.magnetometer.size() >= max_rows)
      return ParseError{ParseErrorCode::too_many_rows,
                        "more than " + std::to_string(max_rows) + " sample rows"};
    out.magnetometer.push_back({v[0], v[1], v[2]});
    if (reader.columns().count() == imu_columns().count()) out.accel.push_back({v[3], v[4], v[5]});
  }
  return out;
}

std::variant<std::vector<Vec3>, ParseError> samples_from_csv(std::string_view text,
                                                             std::size_t max_rows) {
  std::vector<Vec3> out;
  CsvRowReader reader;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    Vec3 v{};
    const CsvRowReader::Line line = reader.next(text.substr(pos, end - pos), v);
    pos = end + 1;
    if (line == CsvRowReader::Line::error) return reader.error();
    if (line != CsvRowReader::Line::row) continue;
    if (out.size() >= max_rows)
      return ParseError{ParseErrorCode::too_many_rows,
                        "more than " + std::to_string(max_rows) + " sample rows"};
    out.push_back(v);
  }
  return out;
}

std::string samples_to_csv(const std::vector<Vec3>& samples) {
  std::string out = "x,y,z\n";
  // Shortest round-trip form of a double is at most 24 characters ("-2.2250738585072014e-308").
  constexpr std::size_t kMaxDoubleChars = 32;
  out.reserve(out.size() + samples.size() * (3 * kMaxDoubleChars / 2));
  char buf[3 * kMaxDoubleChars + 4];
  for (const Vec3& s : samples) {
    char* p = buf;
    char* end = buf + sizeof buf;
    for (std::size_t k = 0; k < 3; ++k) {
      p = std::to_chars(p, end, s[k]).ptr;
      *p++ = k < 2 ? ',' : '\n';
    }
    out.append(buf, static_cast<std::size_t>(p - buf));
  }
  return out;
}

std::string recording_to_csv(const std::vector<Vec3>& magnetometer,
                             const std::vector<Vec3>& accel) {
  if (accel.empty()) return samples_to_csv(magnetometer);
  assert(accel.size() == magnetometer.size() && "accelerometer rows parallel to the samples");
  std::string out = "mx,my,mz,ax,ay,az\n";
  constexpr std::size_t kMaxDoubleChars = 32;  // as in samples_to_csv
  out.reserve(out.size() + magnetometer.size() * (3 * kMaxDoubleChars));
  char buf[6 * kMaxDoubleChars + 8];
  for (std::size_t i = 0; i < magnetometer.size(); ++i) {
    char* p = buf;
    char* end = buf + sizeof buf;
    for (std::size_t k = 0; k < 6; ++k) {
      p = std::to_chars(p, end, k < 3 ? magnetometer[i][k] : accel[i][k - 3]).ptr;
      *p++ = k < 5 ? ',' : '\n';
    }
    out.append(buf, static_cast<std::size_t>(p - buf));
  }
  return out;
}

// ---- time ------------------------------------------------------------------------------------

std::optional<int64_t> parse_rfc3339(std::string_view text) {
  std::size_t pos = 0;
  int year = 0, month = 0, day = 0, hour = 0, minute = 0, second = 0;
  if (!digits(text, &pos, 4, &year) || !expect(text, &pos, '-') || !digits(text, &pos, 2, &month) ||
      !expect(text, &pos, '-') || !digits(text, &pos, 2, &day) || !expect(text, &pos, 'T', 't') ||
      !digits(text, &pos, 2, &hour) || !expect(text, &pos, ':') ||
      !digits(text, &pos, 2, &minute) || !expect(text, &pos, ':') ||
      !digits(text, &pos, 2, &second)) {
    return std::nullopt;
  }
  if (month < 1 || month > 12 || day < 1 ||
      static_cast<unsigned>(day) > days_in_month(year, static_cast<unsigned>(month)) || hour > 23 ||
      minute > 59 || second > 60) {  // 60: a leap second, RFC 3339 §5.7
    return std::nullopt;
  }
  int64_t fraction_us = 0;
  if (pos < text.size() && text[pos] == '.') {
    ++pos;
    std::size_t n = 0;
    int64_t scale = 100'000;
    while (pos < text.size() && text[pos] >= '0' && text[pos] <= '9') {
      fraction_us += (text[pos] - '0') * scale;  // digits past µs: scale 0, truncated
      scale /= 10;
      ++pos;
      ++n;
    }
    if (n == 0) return std::nullopt;
  }
  int64_t offset_s = 0;
  if (pos < text.size() && (text[pos] == 'Z' || text[pos] == 'z')) {
    ++pos;
  } else if (pos < text.size() && (text[pos] == '+' || text[pos] == '-')) {
    const int sign = text[pos] == '-' ? -1 : 1;
    ++pos;
    int oh, om;
    if (!digits(text, &pos, 2, &oh) || !expect(text, &pos, ':') || !digits(text, &pos, 2, &om) ||
        oh > 23 || om > 59) {
      return std::nullopt;
    }
    offset_s = sign * (oh * 3600 + om * 60);
  } else {
    return std::nullopt;
  }
  if (pos != text.size()) return std::nullopt;
  const int64_t days =
      days_from_civil(year, static_cast<unsigned>(month), static_cast<unsigned>(day));
  const int64_t seconds = days * kSecondsPerDay + hour * 3600 + minute * 60 + second - offset_s;
  // An offset can carry 0000-01-01 or 9999-12-31 outside the four-digit years format_rfc3339
  // can write back; refuse those (the time would not round-trip).
  constexpr int64_t kFirstSecond = -62'167'219'200;  // 0000-01-01T00:00:00Z
  constexpr int64_t kLastSecond = 253'402'300'799;   // 9999-12-31T23:59:59Z
  if (seconds < kFirstSecond || seconds > kLastSecond) return std::nullopt;
  return seconds * kMicrosPerSecond + fraction_us;
}

std::string format_rfc3339(int64_t micros) {
  int64_t seconds = micros / kMicrosPerSecond;
  int64_t frac = micros % kMicrosPerSecond;
  if (frac < 0) {
    frac += kMicrosPerSecond;
    --seconds;
  }
  int64_t days = seconds / kSecondsPerDay;
  int64_t sod = seconds % kSecondsPerDay;
  if (sod < 0) {
    sod += kSecondsPerDay;
    --days;
  }
  int64_t y;
  unsigned m, d;
  civil_from_days(days, &y, &m, &d);
  char buf[48];
  int n = std::snprintf(buf, sizeof buf, "%04lld-%02u-%02uT%02lld:%02lld:%02lld",
                        static_cast<long long>(y), m, d, static_cast<long long>(sod / 3600),
                        static_cast<long long>(sod / 60 % 60), static_cast<long long>(sod % 60));
  if (frac != 0)
    n += std::snprintf(buf + n, sizeof buf - n, ".%06lld", static_cast<long long>(frac));
  std::snprintf(buf + n, sizeof buf - n, "Z");
  return buf;
}

// ---- identifiers -----------------------------------------------------------------------------

bool valid_id(std::string_view id) {
  constexpr std::size_t kMaxIdLength = 64;  // fits URLs, log lines and SQLite keys comfortably
  if (id.empty() || id.size() > kMaxIdLength) return false;
  for (char c : id) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == ':' || c == '-';
    if (!ok) return false;
  }
  // ".", ".." are dot-segments that clients and proxies remove from a path (RFC 3986's
  // remove_dot_segments), and some treat any all-dots segment alike: such an id could be stored but
  // never read back.
  return id.find_first_not_of('.') != std::string_view::npos;
}

std::string encode_header_text(std::string_view sentence) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : sentence) {
    if (c >= 0x20 && c < 0x7f && c != '%' && c != ',') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

}  // namespace magcal::wire
