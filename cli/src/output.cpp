// output.cpp — tables, numbers, calibration summaries and error lines of `magcal`.
#include "output.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "magcal/wire.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::cli {

void print_error(const std::string& reason) {
  std::string line = reason;
  std::replace(line.begin(), line.end(), '\n', ' ');
  std::replace(line.begin(), line.end(), '\r', ' ');
  std::cerr << "magcal: " << line << "\n";
}

std::string describe_failure(const HttpResult& result, const std::string& server_url) {
  if (result.status == 0) return "cannot reach " + server_url + ": " + result.transport_error;
  wire::ProblemBody problem;
  std::string ignored;
  std::string line = "HTTP " + std::to_string(result.status);
  if (wire::from_json(nlohmann::json::parse(result.body, nullptr, false), &problem, &ignored)) {
    line.append(" ").append(wire::problem_slug(problem));
    const std::string& words = problem.detail.empty() ? problem.title : problem.detail;
    if (!words.empty()) line += ": " + words;
  } else if (!result.body.empty()) {
    line += ": " + result.body.substr(0, 200);  // not a problem document: show its start
  }
  return line;
}

int failure_status(const HttpResult& result) {
  return result.status == 0 ? kExitUnreachable : kExitFailure;
}

namespace {
// Terminal columns of UTF-8 text (σ, ±, ° are one column, two bytes): count non-continuation bytes.
std::size_t display_width(const std::string& s) {
  std::size_t n = 0;
  for (unsigned char c : s) n += (c & 0xC0) != 0x80;
  return n;
}
}  // namespace

std::string Table::render() const {
  std::vector<std::size_t> width;
  for (const auto& row : rows_) {
    if (width.size() < row.size()) width.resize(row.size(), 0);
    for (std::size_t c = 0; c < row.size(); ++c)
      width[c] = std::max(width[c], display_width(row[c]));
  }
  std::string out;
  for (const auto& row : rows_) {
    std::string line;
    for (std::size_t c = 0; c < row.size(); ++c) {
      line += row[c];
      if (c + 1 < row.size()) line += std::string(width[c] - display_width(row[c]) + 2, ' ');
    }
    out += line + "\n";
  }
  return out;
}

std::string num(double value, int digits) {
  if (!std::isfinite(value)) return value != value ? "nan" : (value > 0 ? "inf" : "-inf");
  char buf[64];
  const double magnitude = std::abs(value);
  if (magnitude != 0.0 && (magnitude < 1e-4 || magnitude >= 1e7))
    std::snprintf(buf, sizeof buf, "%.*e", std::max(digits - 1, 0), value);
  else
    std::snprintf(buf, sizeof buf, "%.*g", digits, value);
  return buf;
}

std::string num(const std::optional<double>& value, int digits) {
  return value ? num(*value, digits) : "-";
}

std::string vec(const Vec3& v, int digits) {
  std::string out(1, '[');  // appended, not "[" + …: GCC 12 misreports that (-Wrestrict)
  for (std::size_t i = 0; i < 3; ++i) out.append(i ? ", " : "").append(num(v[i], digits));
  return out.append("]");
}

std::string time_text(const std::optional<int64_t>& micros) {
  return micros ? wire::format_rfc3339(*micros) : "-";
}

std::string join(const std::vector<std::string>& items, const std::string& separator) {
  std::string out;
  for (const std::string& item : items) out += (out.empty() ? "" : separator) + item;
  return out;
}

std::string unit_text(Unit unit) {
  if (unit == Unit::microtesla) return "\xC2\xB5T";
  return std::string(to_string(unit));
}

std::string with_unit(const std::string& number, Unit unit) {
  return number + " " + unit_text(unit);
}

std::string verdict_line(const Calibration& c) {
  if (c.accepted) return "accepted";
  const std::string reasons = reasons_text(c.reasons);
  return "refused" + (reasons.empty() ? std::string() : ": " + reasons);
}

std::string describe_calibration(const Calibration& c) {
  const std::string unit = unit_text(c.unit);
  const Uncertainty& unc = c.uncertainty;
  Table t({"verdict", verdict_line(c)});
  t.add({"model", std::string(to_string(c.model)) + " (requested " +
                      std::string(to_string(c.requested_model)) + ")"});
  if (!c.model_reason.empty()) t.add({"", c.model_reason});
  t.add({"field strength", num(c.field_strength) + " " + unit + " \xC2\xB1 " +
                               num(unc.field_std, 2) + " (1\xCF\x83)"});
  t.add({"offset", vec(c.offset) + " " + unit});
  t.add({"offset 1\xCF\x83", vec(unc.offset_std, 2) + " " + unit});
  for (std::size_t r = 0; r < 3; ++r) t.add({r == 0 ? "soft iron" : "", vec(c.soft_iron[r], 5)});
  t.add({"radii", vec(c.radii) + " " + unit + " \xC2\xB1 " + vec(unc.radii_std, 2)});
  t.add({"rmse", num(c.rmse, 3) + " " + unit + " (" + num(c.rmse_pct, 3) + " %)"});
  t.add({"coverage", num(c.coverage.fraction * 100, 3) + " % of " +
                         std::to_string(c.coverage.cell_count) + " cells (" +
                         std::to_string(c.coverage.empty_cells.size()) + " empty)"});
  t.add({"samples", std::to_string(c.samples) + " given, " + std::to_string(c.samples_used) +
                        " used, " + std::to_string(c.outliers.size()) + " outliers"});
  for (std::size_t i = 0; i < c.notes.size(); ++i) t.add({i == 0 ? "notes" : "", c.notes[i]});
  return t.render();
}

namespace {
// "1.77°": an angle for humans.
std::string degrees(double value, int digits = 3) { return num(value, digits) + "\xC2\xB0"; }
}  // namespace

std::string describe_alignment(const Alignment& a, bool calibration_accepted) {
  const std::string sigma = " (1\xCF\x83)";
  std::string usable;
  if (!a.identified)
    usable = "NOT IDENTIFIED: " + reasons_text(a.reasons) +
             " - the field in the IMU frame is not usable; the magnetometer calibration is "
             "judged on its own";
  else if (!calibration_accepted)
    usable = "identified, but the calibration is refused: the field in the IMU frame is not usable";
  else
    usable = "identified: the field in the IMU (accelerometer) frame is usable";
  Table t({"alignment", usable});
  t.add({"axis map", a.axis_map + " (accelerometer x, y, z in magnetometer axes; " +
                         std::string(to_string(a.handedness)) + "-handed)"});
  t.add({"misalignment", degrees(a.misalignment_deg) + " \xC2\xB1 " +
                             degrees(a.misalignment_std_deg, 2) + sigma + ", about x, y, z " +
                             vec(a.misalignment_angles_deg, 3) + "\xC2\xB0"});
  t.add({"dip", degrees(a.dip_deg, 4) + " \xC2\xB1 " + degrees(a.dip_std_deg, 2) + sigma +
                    ", residual " + degrees(a.dip_residual_deg) + " rms (axis map alone " +
                    degrees(a.axis_map_dip_residual_deg) + ")"});
  t.add({"heading 1\xCF\x83", degrees(a.heading_std_deg) + " (alignment " +
                                  degrees(a.heading_std_alignment_deg) + ", magnetometer " +
                                  degrees(a.heading_std_magnetometer_deg) + ")"});
  t.add({"static samples", std::to_string(a.static_samples) + " of " + std::to_string(a.samples) +
                               ", " + std::to_string(a.samples_used) + " used, " +
                               std::to_string(a.rejected.size()) + " rejected (dip)"});
  if (a.accel.requested)
    t.add({"accelerometer",
           a.accel.fitted ? "offset " + vec(a.accel.offset) + ", scale " + vec(a.accel.scale, 5)
                          : "not calibrated: " + a.accel.why_not});
  for (std::size_t i = 0; i < a.notes.size(); ++i)
    t.add({i == 0 ? "alignment notes" : "", a.notes[i]});
  return t.render();
}

std::string human_duration(double s) {
  if (!std::isfinite(s)) return "-";
  s = std::abs(s);
  char buf[64];
  if (s < 60)
    std::snprintf(buf, sizeof buf, "%.0f s", s);
  else if (s < 3600)
    std::snprintf(buf, sizeof buf, "%.0f min", s / 60);
  else if (s < 86400)
    std::snprintf(buf, sizeof buf, "%d h %d min", int(s / 3600), int(std::fmod(s, 3600) / 60));
  else
    std::snprintf(buf, sizeof buf, "%d d %d h", int(s / 86400), int(std::fmod(s, 86400) / 3600));
  return buf;
}

std::string relative_time(double offset_s, const std::string& reference) {
  if (!std::isfinite(offset_s)) return "-";
  // Under half a second either way reads as "at": human_duration would print "0 s before".
  if (std::abs(offset_s) < 0.5) return "at " + reference;
  return human_duration(offset_s) + (offset_s > 0 ? " before " : " after ") + reference;
}

}  // namespace magcal::cli
