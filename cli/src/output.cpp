#include "output.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

namespace magcal::cli {

void print_error(const std::string& reason) {
  std::string line = reason;
  std::replace(line.begin(), line.end(), '\n', ' ');
  std::replace(line.begin(), line.end(), '\r', ' ');
  std::cerr << "magcal: " << line << "\n";
}

std::string describe_failure(const HttpResult& result, const std::string& server_url) {
  if (result.status == 0) return "cannot reach " + server_url + ": " + result.transport_error;
  const auto doc = nlohmann::json::parse(result.body, nullptr, false);
  std::string slug, detail;
  if (doc.is_object()) {
    if (doc.contains("type") && doc["type"].is_string()) {
      slug = doc["type"].get<std::string>();
      if (const auto slash = slug.rfind('/'); slash != std::string::npos) slug.erase(0, slash + 1);
    }
    if (doc.contains("detail") && doc["detail"].is_string())
      detail = doc["detail"];
    else if (doc.contains("title") && doc["title"].is_string())
      detail = doc["title"];
  }
  std::string line = "HTTP " + std::to_string(result.status);
  if (!slug.empty()) line += " " + slug;
  if (!detail.empty())
    line += ": " + detail;
  else if (slug.empty() && !result.body.empty())
    line += ": " + result.body.substr(0, 200);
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

std::string num(const nlohmann::json& value, int digits) {
  return value.is_number() ? num(value.get<double>(), digits) : "-";
}

std::string vec(const nlohmann::json& array, int digits) {
  if (!array.is_array()) return "-";
  std::string out = "[";
  for (std::size_t i = 0; i < array.size(); ++i) out += (i ? ", " : "") + num(array[i], digits);
  return out + "]";
}

std::string text(const nlohmann::json& value) {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_null()) return "-";
  if (value.is_boolean()) return value.get<bool>() ? "yes" : "no";
  if (value.is_number()) return num(value);
  return value.dump();
}

std::string join_strings(const nlohmann::json& array, const std::string& separator) {
  if (!array.is_array()) return "";
  std::string out;
  for (const auto& item : array) out += (out.empty() ? "" : separator) + text(item);
  return out;
}

namespace {
const nlohmann::json& field(const nlohmann::json& doc, const char* key) {
  static const nlohmann::json null;
  return doc.is_object() && doc.contains(key) ? doc[key] : null;
}
}  // namespace

std::string verdict_line(const nlohmann::json& c) {
  if (field(c, "accepted").is_boolean() && c["accepted"].get<bool>()) return "accepted";
  const std::string reasons = join_strings(field(c, "reasons"));
  return "refused" + (reasons.empty() ? std::string() : ": " + reasons);
}

std::string describe_calibration(const nlohmann::json& c) {
  const std::string unit = text(field(c, "unit"));
  const auto& unc = field(c, "uncertainty");
  const auto& cov = field(c, "coverage");
  Table t({"verdict", verdict_line(c)});
  std::string model = text(field(c, "model"));
  if (field(c, "requested_model").is_string())
    model += " (requested " + text(c["requested_model"]) + ")";
  t.add({"model", model});
  if (field(c, "model_reason").is_string() && !c["model_reason"].get<std::string>().empty())
    t.add({"", text(c["model_reason"])});
  t.add({"field strength", num(field(c, "field_strength")) + " " + unit +
                               (field(unc, "field_std").is_number()
                                    ? " \xC2\xB1 " + num(unc["field_std"], 2) + " (1\xCF\x83)"
                                    : "")});
  t.add({"offset", vec(field(c, "offset")) + " " + unit});
  if (field(unc, "offset_std").is_array())
    t.add({"offset 1\xCF\x83", vec(unc["offset_std"], 2) + " " + unit});
  const auto& a = field(c, "soft_iron");
  for (std::size_t r = 0; a.is_array() && r < a.size(); ++r)
    t.add({r == 0 ? "soft iron" : "", vec(a[r], 5)});
  if (field(c, "radii").is_array())
    t.add(
        {"radii",
         vec(c["radii"]) + " " + unit +
             (field(unc, "radii_std").is_array() ? " \xC2\xB1 " + vec(unc["radii_std"], 2) : "")});
  t.add({"rmse",
         num(field(c, "rmse"), 3) + " " + unit + " (" + num(field(c, "rmse_pct"), 3) + " %)"});
  if (cov.is_object()) {
    std::string line =
        num(field(cov, "fraction").is_number() ? cov["fraction"].get<double>() * 100 : NAN, 3) +
        " % of " + text(field(cov, "cells")) + " cells";
    if (field(cov, "empty_cells").is_array())
      line += " (" + std::to_string(cov["empty_cells"].size()) + " empty)";
    t.add({"coverage", line});
  }
  t.add({"samples", text(field(c, "samples")) + " given, " + text(field(c, "samples_used")) +
                        " used, " +
                        std::to_string(field(c, "outliers").is_array() ? c["outliers"].size() : 0) +
                        " outliers"});
  const auto& notes = field(c, "notes");
  for (std::size_t i = 0; notes.is_array() && i < notes.size(); ++i)
    t.add({i == 0 ? "notes" : "", text(notes[i])});
  return t.render();
}

std::string human_duration(double s) {
  if (!std::isfinite(s)) return "-";
  const bool negative = s < 0;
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
  std::string out(negative ? "-" : "");
  out.append(buf);
  return out;
}

}  // namespace magcal::cli
