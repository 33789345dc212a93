// responses.cpp — encoders and decoders of the response bodies (see magcal/wire/responses.hpp).
//
// Each pair is written side by side so a member added to one is seen missing from the other;
// tests/api/wire_test.cpp round-trips every body through both.
#include "magcal/wire/responses.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "json_reader.hpp"
#include "magcal/wire.hpp"

namespace magcal::wire {
namespace {

using detail::ObjectReader;
using nlohmann::json;

json vec(const Vec3& v) { return json::array({v[0], v[1], v[2]}); }
json optional_number(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }
json optional_integer(const std::optional<int64_t>& v) { return v ? json(*v) : json(nullptr); }
json optional_string(const std::optional<std::string>& v) { return v ? json(*v) : json(nullptr); }
json optional_time(const std::optional<int64_t>& v) {
  return v ? json(format_rfc3339(*v)) : json(nullptr);
}
template <class T>
json array_of(const std::vector<T>& items) {
  json out = json::array();
  for (const T& item : items) out.push_back(to_json(item));
  return out;
}

// StaleReason has no parser in fit/: the names its to_string gives, looked up here.
std::optional<StaleReason> parse_stale_reason(std::string_view text) {
  for (StaleReason r : {StaleReason::age, StaleReason::temperature})
    if (to_string(r) == text) return r;
  return std::nullopt;
}

json change_json(const DriftChange& c) {
  return {{"from_batch_id", c.from_batch_id},
          {"to_batch_id", c.to_batch_id},
          {"elapsed_seconds", c.elapsed_s},
          {"offset_delta", vec(c.offset_delta)},
          {"offset_delta_norm", c.offset_delta_norm},
          {"radii_delta", vec(c.radii_delta)},
          {"field_delta", c.field_delta},
          {"mahalanobis", c.mahalanobis},
          {"mahalanobis_squared", c.mahalanobis_squared},
          {"radii_mahalanobis_squared", c.radii_mahalanobis_squared},
          {"bound", c.bound},
          {"covariance_floored", c.covariance_floored},
          {"verdict", std::string(to_string(c.verdict))}};
}

bool read_verdict(ObjectReader& r, const char* key, DriftVerdict* out) {
  std::string text;
  r.string(key, &text);
  if (!r.ok()) return false;
  if (auto v = parse_drift_verdict(text)) {
    *out = *v;
    return true;
  }
  r.fail(std::string("'") + key + "' must be stable, drifting or recalibrate");
  return false;
}

bool change_from_json(const json& doc, DriftChange* c, std::string* error) {
  ObjectReader r(doc, error);
  r.integer("from_batch_id", &c->from_batch_id);
  r.integer("to_batch_id", &c->to_batch_id);
  r.number("elapsed_seconds", &c->elapsed_s);
  r.vec3("offset_delta", &c->offset_delta);
  r.number("offset_delta_norm", &c->offset_delta_norm);
  r.vec3("radii_delta", &c->radii_delta);
  r.number("field_delta", &c->field_delta);
  r.number("mahalanobis", &c->mahalanobis);
  r.number("mahalanobis_squared", &c->mahalanobis_squared);
  r.number("radii_mahalanobis_squared", &c->radii_mahalanobis_squared);
  std::optional<double> bound;  // optional: servers before the repeatability model omit it
  r.number("bound", &bound);
  c->bound = bound.value_or(0.0);
  r.boolean("covariance_floored", &c->covariance_floored);
  read_verdict(r, "verdict", &c->verdict);
  return r.ok();
}

json repeatability_json(const Repeatability& p) {
  return {{"count", p.count},
          {"offset_rmse", vec(p.offset_rmse)},
          {"radii_rmse", vec(p.radii_rmse)},
          {"field_rmse", p.field_rmse},
          {"offset_mean", vec(p.offset_mean)},
          {"radii_mean", vec(p.radii_mean)},
          {"field_mean", p.field_mean},
          {"offset_total_std", vec(p.offset_total_std)},
          {"radii_total_std", vec(p.radii_total_std)},
          {"field_total_std", p.field_total_std}};
}

bool repeatability_from_json(const json& doc, Repeatability* p, std::string* error) {
  ObjectReader r(doc, error);
  int64_t count = 0;
  r.integer("count", &count);
  r.vec3("offset_rmse", &p->offset_rmse);
  r.vec3("radii_rmse", &p->radii_rmse);
  r.number("field_rmse", &p->field_rmse);
  r.vec3("offset_mean", &p->offset_mean);
  r.vec3("radii_mean", &p->radii_mean);
  r.number("field_mean", &p->field_mean);
  r.vec3("offset_total_std", &p->offset_total_std);
  r.vec3("radii_total_std", &p->radii_total_std);
  r.number("field_total_std", &p->field_total_std);
  if (r.ok() && count < 0) r.fail("'count' must not be negative");
  p->count = static_cast<std::size_t>(count);
  return r.ok();
}

// An optional member decoded by a local reader (fit/ types without a wire::from_json of their own).
template <class T, class Read>
bool optional_member(const json& doc, const char* key, std::optional<T>* out, Read read,
                     std::string* error) {
  out->reset();
  auto it = doc.find(key);
  if (it == doc.end() || it->is_null()) return true;
  std::string inner;
  if (read(*it, &out->emplace(), &inner)) return true;
  *error = std::string("'") + key + "': " + inner;
  return false;
}

json scatter_json(const ScatterEstimate& e) {
  return {{"tau", e.tau},
          {"prior_tau", e.prior_tau},
          {"history_tau", optional_number(e.history_tau)},
          {"history_dof", e.history_dof},
          {"dof", e.dof},
          {"prior_dof", e.prior_dof}};
}

bool scatter_from_json(const json& doc, ScatterEstimate* e, std::string* error) {
  ObjectReader r(doc, error);
  r.number("tau", &e->tau);
  r.number("prior_tau", &e->prior_tau);
  r.number("history_tau", &e->history_tau);
  r.number("history_dof", &e->history_dof);
  r.number("dof", &e->dof);
  r.number("prior_dof", &e->prior_dof);
  return r.ok();
}

json step_json(const DriftStep& s) {
  return {{"reference_count", s.reference_count},
          {"reference_from_batch_id", s.reference_from_batch_id},
          {"against_trend", s.against_trend},
          {"change", change_json(s.change)}};
}

bool step_from_json(const json& doc, DriftStep* s, std::string* error) {
  ObjectReader r(doc, error);
  int64_t count = 0;
  r.integer("reference_count", &count);
  s->reference_count = static_cast<std::size_t>(std::max<int64_t>(count, 0));
  r.integer("reference_from_batch_id", &s->reference_from_batch_id);
  r.boolean("against_trend", &s->against_trend);
  if (!r.ok()) return false;
  auto it = doc.find("change");
  if (it == doc.end() || !change_from_json(*it, &s->change, error)) {
    if (it == doc.end()) *error = "missing 'change'";
    return false;
  }
  return true;
}

json trend_json(const DriftTrend& t) {
  return {{"count", t.count},
          {"span_days", t.span_days},
          {"offset_slope_per_day", vec(t.offset_slope_per_day)},
          {"offset_slope_std", vec(t.offset_slope_std)},
          {"offset_chi2", t.offset_chi2},
          {"radii_slope_per_day", vec(t.radii_slope_per_day)},
          {"radii_slope_std", vec(t.radii_slope_std)},
          {"radii_chi2", t.radii_chi2},
          {"bound", t.bound},
          {"detected", t.detected}};
}

bool trend_from_json(const json& doc, DriftTrend* t, std::string* error) {
  ObjectReader r(doc, error);
  int64_t count = 0;
  r.integer("count", &count);
  t->count = static_cast<std::size_t>(std::max<int64_t>(count, 0));
  r.number("span_days", &t->span_days);
  r.vec3("offset_slope_per_day", &t->offset_slope_per_day);
  r.vec3("offset_slope_std", &t->offset_slope_std);
  r.number("offset_chi2", &t->offset_chi2);
  r.vec3("radii_slope_per_day", &t->radii_slope_per_day);
  r.vec3("radii_slope_std", &t->radii_slope_std);
  r.number("radii_chi2", &t->radii_chi2);
  r.number("bound", &t->bound);
  r.boolean("detected", &t->detected);
  return r.ok();
}

// [[x, y, z], …] ↔ std::vector<Vec3>; [n, …] with null for non-finite ↔ std::vector<double>.
json vec_list(const std::vector<Vec3>& items) {
  json out = json::array();
  for (const Vec3& v : items) out.push_back(vec(v));
  return out;
}

bool vec_list_from_json(const json& doc, const char* key, std::vector<Vec3>* out,
                        std::string* error) {
  out->clear();
  auto it = doc.find(key);
  bool good = it != doc.end() && it->is_array();
  for (std::size_t i = 0; good && i < it->size(); ++i) {
    const json& v = (*it)[i];
    good =
        v.is_array() && v.size() == 3 && v[0].is_number() && v[1].is_number() && v[2].is_number();
    if (good) out->push_back({v[0].get<double>(), v[1].get<double>(), v[2].get<double>()});
  }
  if (!good) *error = std::string("'") + key + "' must be an array of [x, y, z] numbers";
  return good;
}

bool numbers_or_nan_from_json(const json& doc, const char* key, std::vector<double>* out,
                              std::string* error) {
  out->clear();
  auto it = doc.find(key);
  bool good = it != doc.end() && it->is_array();
  for (std::size_t i = 0; good && i < it->size(); ++i) {
    const json& v = (*it)[i];
    good = v.is_number() || v.is_null();
    if (good)
      out->push_back(v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>());
  }
  if (!good) *error = std::string("'") + key + "' must be an array of numbers or nulls";
  return good;
}

json finite_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json quantity_drift_json(const AlignmentQuantityDrift& q) {
  return {{"count", q.count},
          {"scatter", scatter_json(q.scatter)},
          {"newest_deg", q.newest_deg},
          {"reference_deg", q.reference_deg},
          {"change_deg", q.change_deg},
          {"mahalanobis_squared", q.mahalanobis_squared},
          {"step_bound", finite_or_null(q.step_bound)},
          {"step", q.step},
          {"slope_deg_per_day", optional_number(q.slope_deg_per_day)},
          {"trend_chi2", q.trend_chi2},
          {"trend_bound", finite_or_null(q.trend_bound)},
          {"trend", q.trend}};
}

bool quantity_drift_from_json(const json& doc, AlignmentQuantityDrift* out, std::string* error) {
  ObjectReader r(doc, error);
  int64_t count = 0;
  r.integer("count", &count);
  out->count = static_cast<std::size_t>(std::max<int64_t>(count, 0));
  r.number("newest_deg", &out->newest_deg);
  r.number("reference_deg", &out->reference_deg);
  r.number("change_deg", &out->change_deg);
  r.number("mahalanobis_squared", &out->mahalanobis_squared);
  r.number_or_nan("step_bound", &out->step_bound);
  r.boolean("step", &out->step);
  r.number("slope_deg_per_day", &out->slope_deg_per_day);
  r.number("trend_chi2", &out->trend_chi2);
  r.number_or_nan("trend_bound", &out->trend_bound);
  r.boolean("trend", &out->trend);
  if (!r.ok()) return false;
  auto scatter = doc.find("scatter");
  std::string inner;
  if (scatter == doc.end() || !scatter_from_json(*scatter, &out->scatter, &inner)) {
    *error = "'scatter': " + (inner.empty() ? std::string("missing") : inner);
    return false;
  }
  return true;
}

json alignment_drift_json(const AlignmentDrift& a) {
  return {{"count", a.count},
          {"axis_map", a.axis_map},
          {"axis_map_changed", a.axis_map_changed},
          {"previous_axis_map", optional_string(a.previous_axis_map)},
          {"remounted", a.remounted},
          {"environment_changed", a.environment_changed},
          {"drifting", a.drifting},
          {"verdict", std::string(to_string(a.verdict))},
          {"misalignment", quantity_drift_json(a.misalignment)},
          {"dip", quantity_drift_json(a.dip)}};
}

bool alignment_drift_from_json(const json& doc, AlignmentDrift* out, std::string* error) {
  ObjectReader r(doc, error);
  int64_t count = 0;
  r.integer("count", &count);
  out->count = static_cast<std::size_t>(std::max<int64_t>(count, 0));
  r.string("axis_map", &out->axis_map);
  r.boolean("axis_map_changed", &out->axis_map_changed);
  r.string("previous_axis_map", &out->previous_axis_map);
  r.boolean("remounted", &out->remounted);
  r.boolean("environment_changed", &out->environment_changed);
  r.boolean("drifting", &out->drifting);
  read_verdict(r, "verdict", &out->verdict);
  if (!r.ok()) return false;
  for (const auto& [key, quantity] :
       {std::pair<const char*, AlignmentQuantityDrift*>{"misalignment", &out->misalignment},
        {"dip", &out->dip}}) {
    auto it = doc.find(key);
    std::string inner;
    if (it == doc.end() || !quantity_drift_from_json(*it, quantity, &inner)) {
      *error = std::string("'") + key + "': " + (inner.empty() ? "missing" : inner);
      return false;
    }
  }
  return true;
}

}  // namespace

// ---- problem, status ----------------------------------------------------------------------------

std::string_view problem_slug(const ProblemBody& problem) {
  const std::string_view type = problem.type;
  const auto slash = type.rfind('/');
  return slash == std::string_view::npos ? type : type.substr(slash + 1);
}

json to_json(const ProblemBody& b) {
  json doc = {{"type", b.type},
              {"title", b.title},
              {"status", b.status},
              {"detail", b.detail},
              {"instance", b.instance}};
  if (!b.request_id.empty()) doc["request_id"] = b.request_id;
  return doc;
}

bool from_json(const json& doc, ProblemBody* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("type", &out->type);
  r.string("title", &out->title);
  int64_t status = 0;
  r.integer("status", &status);
  out->status = static_cast<int>(status);
  std::optional<std::string> detail, instance, request_id;
  r.string("detail", &detail);
  r.string("instance", &instance);
  r.string("request_id", &request_id);
  out->detail = detail.value_or("");
  out->instance = instance.value_or("");
  out->request_id = request_id.value_or("");
  if (r.ok() && (status < 100 || status > 599)) r.fail("'status' must be an HTTP status");
  return r.ok();
}

json to_json(const StatusBody& b) {
  json out = {{"status", b.status}};
  if (b.writable) out["writable"] = *b.writable;
  return out;
}

bool from_json(const json& doc, StatusBody* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("status", &out->status);
  if (doc.is_object() && doc.contains("writable") && doc["writable"].is_boolean())
    out->writable = doc["writable"].get<bool>();
  return r.ok();
}

// ---- reasons, calibration
// -------------------------------------------------------------------------

json to_json(const std::vector<Reason>& reasons) {
  json out = json::array();
  for (Reason reason : reasons) out.push_back(std::string(to_string(reason)));
  return out;
}

bool from_json(const json& doc, std::vector<Reason>* out, std::string* error) {
  out->clear();
  if (!doc.is_array()) {
    *error = "reasons must be an array of strings";
    return false;
  }
  for (const json& name : doc) {
    std::optional<Reason> reason =
        name.is_string() ? parse_reason(name.get_ref<const std::string&>()) : std::nullopt;
    if (!reason) {
      *error = "unknown reason " + name.dump();
      return false;
    }
    out->push_back(*reason);
  }
  return true;
}

bool from_json(const json& doc, Calibration* out, std::string* error) {
  std::optional<Calibration> c = calibration_from_json(doc, error);
  if (c) *out = std::move(*c);
  return c.has_value();
}

// ---- uploads ------------------------------------------------------------------------------------

json to_json(const UploadDrift& d) {
  return {{"verdict", std::string(to_string(d.verdict))},
          {"reason", d.reason},
          {"mahalanobis", optional_number(d.mahalanobis)},
          {"against_batch_id", optional_integer(d.against_batch_id)},
          {"compared", d.compared},
          {"alignment", d.alignment ? alignment_drift_json(*d.alignment) : json(nullptr)}};
}

bool from_json(const json& doc, UploadDrift* out, std::string* error) {
  ObjectReader r(doc, error);
  read_verdict(r, "verdict", &out->verdict);
  r.string("reason", &out->reason);
  r.number("mahalanobis", &out->mahalanobis);
  r.integer("against_batch_id", &out->against_batch_id);
  std::optional<int64_t> compared;  // optional: servers before the shared window omit it
  r.integer("compared", &compared);
  out->compared = static_cast<std::size_t>(std::max<int64_t>(compared.value_or(0), 0));
  return r.ok() &&
         optional_member(doc, "alignment", &out->alignment, alignment_drift_from_json, error);
}

json to_json(const UploadResult& u) {
  return {{"batch_id", u.batch_id},
          {"device_id", u.device_id},
          {"recorded_at", format_rfc3339(u.recorded_at_us)},
          {"created_at", format_rfc3339(u.created_at_us)},
          {"temperature_c", optional_number(u.temperature_c)},
          {"accepted", u.calibration.accepted},
          {"reasons", to_json(u.calibration.reasons)},
          {"current", u.current},
          {"drift", u.drift ? to_json(*u.drift) : json(nullptr)},
          {"calibration", to_json(u.calibration, u.alignment)}};
}

bool from_json(const json& doc, UploadResult* out, std::string* error) {
  ObjectReader r(doc, error);
  r.integer("batch_id", &out->batch_id);
  r.string("device_id", &out->device_id);
  r.time("recorded_at", &out->recorded_at_us);
  r.time("created_at", &out->created_at_us);
  r.number("temperature_c", &out->temperature_c);
  r.boolean("current", &out->current);
  r.object("drift", &out->drift);
  r.object("calibration", &out->calibration);
  return r.ok() && alignment_of_document(doc["calibration"], &out->alignment, error);
}

json to_json(const NotReady& n) { return {{"device_id", n.device_id}, {"reason", n.reason}}; }

bool from_json(const json& doc, NotReady* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("device_id", &out->device_id);
  r.string("reason", &out->reason);
  return r.ok();
}

json to_json(const SuitUploadAnswer& a) {
  return {{"suit_id", a.suit_id},
          {"ready", a.ready},
          {"all_accepted", a.all_accepted},
          {"devices", array_of(a.devices)},
          {"not_ready", array_of(a.not_ready)}};
}

bool from_json(const json& doc, SuitUploadAnswer* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("suit_id", &out->suit_id);
  r.boolean("ready", &out->ready);
  r.boolean("all_accepted", &out->all_accepted);
  r.array("devices", &out->devices);
  r.array("not_ready", &out->not_ready);
  return r.ok();
}

// ---- calibration fetch
// ----------------------------------------------------------------------------

namespace {
// Every member of the fetch but "calibration", in the documented order.
json fetch_thermal_json(const FetchThermal& t) {
  return {{"temperature_c", t.temperature_c},
          {"offset_at_reference", vec(t.offset_at_reference)},
          {"offset_std", vec(t.offset_std)},
          {"extrapolated", t.extrapolated},
          {"uncompensated_offset", vec(t.uncompensated_offset)},
          {"calibration_temperature_c", optional_number(t.calibration_temperature_c)},
          {"reference_c", t.reference_c},
          {"order", t.order},
          {"unit", std::string(to_string(t.unit))}};
}

bool fetch_thermal_from_json(const json& doc, FetchThermal* t, std::string* error) {
  ObjectReader r(doc, error);
  r.number("temperature_c", &t->temperature_c);
  r.vec3("offset_at_reference", &t->offset_at_reference);
  r.vec3("offset_std", &t->offset_std);
  r.boolean("extrapolated", &t->extrapolated);
  r.vec3("uncompensated_offset", &t->uncompensated_offset);
  r.number("calibration_temperature_c", &t->calibration_temperature_c);
  r.number("reference_c", &t->reference_c);
  int64_t order = 0;
  r.integer("order", &order);
  t->order = static_cast<int>(order);
  r.unit("unit", &t->unit);
  return r.ok();
}

json fetch_head(const CalibrationFetch& f) {
  json head = {{"device_id", f.device_id},
               {"batch_id", f.batch_id},
               {"recorded_at", format_rfc3339(f.recorded_at_us)},
               {"created_at", format_rfc3339(f.created_at_us)},
               {"temperature_c", optional_number(f.temperature_c)},
               {"accepted", f.accepted}};
  if (f.at) {
    head["at"] = format_rfc3339(f.at->at_us);
    head["policy"] = f.at->policy;
    head["age_seconds"] = f.at->age_s;
  }
  if (f.suit_id) head["suit_id"] = *f.suit_id;
  head["meta"] = f.meta;
  if (f.thermal) head["thermal"] = fetch_thermal_json(*f.thermal);
  return head;
}
}  // namespace

json to_json(const CalibrationFetch& f) {
  json doc = fetch_head(f);
  doc["calibration"] = to_json(f.calibration, f.alignment);
  return doc;
}

std::string render_calibration_fetch(const CalibrationFetch& fetch,
                                     std::string_view calibration_document) {
  std::string text = fetch_head(fetch).dump(-1, ' ', false, json::error_handler_t::replace);
  text.pop_back();  // the head's closing '}'
  text += ",\"calibration\":";
  text += calibration_document.empty() ? std::string_view("null") : calibration_document;
  text += '}';
  return text;
}

bool from_json(const json& doc, CalibrationFetch* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("device_id", &out->device_id);
  r.integer("batch_id", &out->batch_id);
  r.time("recorded_at", &out->recorded_at_us);
  r.time("created_at", &out->created_at_us);
  r.number("temperature_c", &out->temperature_c);
  r.boolean("accepted", &out->accepted);
  std::optional<int64_t> at_us;
  r.time("at", &at_us);
  if (at_us) {
    CalibrationFetch::At& at = out->at.emplace();
    at.at_us = *at_us;
    r.string("policy", &at.policy);
    r.number("age_seconds", &at.age_s);
  } else {
    out->at.reset();
  }
  r.string("suit_id", &out->suit_id);
  if (doc.is_object() && doc.contains("meta") && doc["meta"].is_object()) out->meta = doc["meta"];
  r.object("calibration", &out->calibration);
  return r.ok() && optional_member(doc, "thermal", &out->thermal, fetch_thermal_from_json, error) &&
         alignment_of_document(doc["calibration"], &out->alignment, error);
}

// ---- summaries, history, devices ---------------------------------------------------------------

CalibrationSummary::Numbers summary_numbers(const Calibration& c) {
  CalibrationSummary::Numbers n;
  n.offset = c.offset;
  n.radii = c.radii;
  n.field_strength = c.field_strength;
  n.rmse_pct = c.rmse_pct;
  n.offset_std = c.uncertainty.offset_std;
  n.radii_std = c.uncertainty.radii_std;
  n.coverage_fraction = c.coverage.fraction;
  n.unit = c.unit;
  n.alignment = c.alignment_summary;
  return n;
}

json to_json(const CalibrationSummary& s) {
  json item = {{"batch_id", s.batch_id},
               {"recorded_at", format_rfc3339(s.recorded_at_us)},
               {"created_at", format_rfc3339(s.created_at_us)},
               {"accepted", s.accepted},
               {"model", s.model},
               {"rmse", std::isfinite(s.rmse) ? json(s.rmse) : json(nullptr)},
               {"temperature_c", optional_number(s.temperature_c)},
               {"reasons", to_json(s.reasons)}};
  if (s.numbers) {
    const CalibrationSummary::Numbers& n = *s.numbers;
    item["offset"] = vec(n.offset);
    item["radii"] = vec(n.radii);
    item["field_strength"] = n.field_strength;
    item["rmse_pct"] = n.rmse_pct;
    item["offset_std"] = vec(n.offset_std);
    item["radii_std"] = vec(n.radii_std);
    item["coverage_fraction"] = n.coverage_fraction;
    item["unit"] = std::string(to_string(n.unit));
    if (n.alignment) item["alignment"] = to_json(*n.alignment);
  }
  if (s.suit_id) item["suit_id"] = *s.suit_id;
  if (s.meta) item["meta"] = *s.meta;
  return item;
}

bool from_json(const json& doc, CalibrationSummary* out, std::string* error) {
  ObjectReader r(doc, error);
  r.integer("batch_id", &out->batch_id);
  r.time("recorded_at", &out->recorded_at_us);
  r.time("created_at", &out->created_at_us);
  r.boolean("accepted", &out->accepted);
  r.string("model", &out->model);
  r.number_or_nan("rmse", &out->rmse);
  r.number("temperature_c", &out->temperature_c);
  r.object("reasons", &out->reasons);
  out->numbers.reset();
  if (r.ok() && doc.contains("offset") && !doc["offset"].is_null()) {
    CalibrationSummary::Numbers& n = out->numbers.emplace();
    r.vec3("offset", &n.offset);
    r.vec3("radii", &n.radii);
    r.number("field_strength", &n.field_strength);
    r.number("rmse_pct", &n.rmse_pct);
    r.vec3("offset_std", &n.offset_std);
    r.vec3("radii_std", &n.radii_std);
    r.number("coverage_fraction", &n.coverage_fraction);
    r.unit("unit", &n.unit);
    if (r.ok() && !read_alignment_summary(doc, &n.alignment, error)) return false;
  }
  r.string("suit_id", &out->suit_id);
  out->meta.reset();
  if (doc.is_object() && doc.contains("meta") && doc["meta"].is_object()) out->meta = doc["meta"];
  return r.ok();
}

json to_json(const HistoryPage& p) {
  return {{"device_id", p.device_id},
          {"items", array_of(p.items)},
          {"next_cursor", optional_string(p.next_cursor)}};
}

bool from_json(const json& doc, HistoryPage* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("device_id", &out->device_id);
  r.array("items", &out->items);
  r.string("next_cursor", &out->next_cursor);
  return r.ok();
}

json to_json(const DeviceEntry& d) {
  return {{"device_id", d.device_id},
          {"batches", d.batches},
          {"accepted_batches", d.accepted_batches},
          {"last_upload", optional_time(d.last_upload_us)},
          {"current", d.current ? to_json(*d.current) : json(nullptr)}};
}

bool from_json(const json& doc, DeviceEntry* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("device_id", &out->device_id);
  r.integer("batches", &out->batches);
  r.integer("accepted_batches", &out->accepted_batches);
  r.time("last_upload", &out->last_upload_us);
  r.object("current", &out->current);
  return r.ok();
}

json to_json(const DeviceList& l) {
  return {{"devices", array_of(l.devices)}, {"next_cursor", optional_string(l.next_cursor)}};
}

bool from_json(const json& doc, DeviceList* out, std::string* error) {
  ObjectReader r(doc, error);
  r.array("devices", &out->devices);
  r.string("next_cursor", &out->next_cursor);
  return r.ok();
}

// ---- samples ------------------------------------------------------------------------------------

json to_json(const BatchSamplesBody& b) {
  json samples = json::array();
  for (const Vec3& s : b.samples) samples.push_back(vec(s));
  json doc = {{"device_id", b.device_id},
              {"batch_id", b.batch_id},
              {"unit", b.unit},
              {"count", b.samples.size()},
              {"samples", std::move(samples)}};
  if (!b.accel.empty()) {
    json accel = json::array();
    for (const Vec3& a : b.accel) accel.push_back(vec(a));
    doc["accel"] = std::move(accel);
    doc["accel_convention"] = b.accel_convention.value_or("specific_force");
  }
  return doc;
}

bool from_json(const json& doc, BatchSamplesBody* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("device_id", &out->device_id);
  r.integer("batch_id", &out->batch_id);
  r.string("unit", &out->unit);
  if (!r.ok()) return false;
  auto parsed = samples_from_json(doc.contains("samples") ? doc["samples"] : json());
  if (auto* e = std::get_if<ParseError>(&parsed)) {
    *error = "'samples': " + e->detail;
    return false;
  }
  out->samples = std::move(std::get<std::vector<Vec3>>(parsed));
  out->accel.clear();
  out->accel_convention.reset();
  if (auto it = doc.find("accel"); it != doc.end() && !it->is_null()) {
    auto accel = accel_from_json(*it);
    if (auto* e = std::get_if<ParseError>(&accel)) {
      *error = "'accel': " + e->detail;
      return false;
    }
    out->accel = std::move(std::get<std::vector<Vec3>>(accel));
    std::string convention = "specific_force";
    r.string("accel_convention", &convention);
    out->accel_convention = convention;
  }
  return r.ok();
}

// ---- drift --------------------------------------------------------------------------------------

json to_json(const DriftReport& report) {
  json stale_reasons = json::array();
  for (StaleReason r : report.stale_reasons) stale_reasons.push_back(std::string(to_string(r)));
  return {
      {"count", report.count},
      {"verdict", std::string(to_string(report.verdict))},
      {"reason", report.reason},
      {"stale", report.stale},
      {"stale_reasons", std::move(stale_reasons)},
      {"stale_notes", report.stale_notes},
      {"age_seconds", optional_number(report.age_s)},
      {"temperature_delta_c", optional_number(report.temperature_delta_c)},
      {"repeatability",
       report.repeatability ? repeatability_json(*report.repeatability) : json(nullptr)},
      {"latest_change", report.latest_change ? change_json(*report.latest_change) : json(nullptr)},
      {"baseline_change",
       report.baseline_change ? change_json(*report.baseline_change) : json(nullptr)},
      {"unit", std::string(to_string(report.unit))},
      {"left_out_units", report.left_out_units},
      {"left_out_temperature", report.left_out_temperature},
      {"scatter",
       {{"offset", scatter_json(report.offset_scatter)},
        {"radii", scatter_json(report.radii_scatter)},
        {"field", scatter_json(report.field_scatter)}}},
      {"segment_start", report.segment_start},
      {"step", report.step ? step_json(*report.step) : json(nullptr)},
      {"trend", report.trend ? trend_json(*report.trend) : json(nullptr)},
      {"thermal", report.thermal ? to_json(*report.thermal) : json(nullptr)},
      {"thermally_compensated", report.thermally_compensated},
      {"alignment", report.alignment ? alignment_drift_json(*report.alignment) : json(nullptr)}};
}

bool from_json(const json& doc, DriftReport* out, std::string* error) {
  ObjectReader r(doc, error);
  int64_t count = 0;
  r.integer("count", &count);
  out->count = static_cast<std::size_t>(std::max<int64_t>(count, 0));
  read_verdict(r, "verdict", &out->verdict);
  r.string("reason", &out->reason);
  r.boolean("stale", &out->stale);
  std::vector<std::string> stale_reasons;
  r.strings("stale_reasons", &stale_reasons);
  out->stale_reasons.clear();
  for (const std::string& name : stale_reasons) {
    if (auto reason = parse_stale_reason(name))
      out->stale_reasons.push_back(*reason);
    else
      r.fail("unknown stale reason '" + name + "'");
  }
  r.strings("stale_notes", &out->stale_notes);
  r.number("age_seconds", &out->age_s);
  r.number("temperature_delta_c", &out->temperature_delta_c);
  if (!r.ok()) return false;
  r.unit("unit", &out->unit);
  int64_t left_out_units = 0, left_out_temperature = 0, segment_start = 0;
  r.integer("left_out_units", &left_out_units);
  r.integer("left_out_temperature", &left_out_temperature);
  r.integer("segment_start", &segment_start);
  r.boolean("thermally_compensated", &out->thermally_compensated);
  if (!r.ok()) return false;
  out->left_out_units = static_cast<std::size_t>(std::max<int64_t>(left_out_units, 0));
  out->left_out_temperature = static_cast<std::size_t>(std::max<int64_t>(left_out_temperature, 0));
  out->segment_start = static_cast<std::size_t>(std::max<int64_t>(segment_start, 0));
  auto scatter = doc.find("scatter");
  if (scatter == doc.end() || !scatter->is_object()) {
    *error = "missing 'scatter'";
    return false;
  }
  const std::pair<const char*, ScatterEstimate*> families[] = {{"offset", &out->offset_scatter},
                                                               {"radii", &out->radii_scatter},
                                                               {"field", &out->field_scatter}};
  for (const auto& [key, estimate] : families) {
    std::string inner;
    auto it = scatter->find(key);
    if (it == scatter->end() || !scatter_from_json(*it, estimate, &inner)) {
      *error = std::string("'scatter.") + key + "': " + (inner.empty() ? "missing" : inner);
      return false;
    }
  }
  return optional_member(doc, "repeatability", &out->repeatability, repeatability_from_json,
                         error) &&
         optional_member(doc, "latest_change", &out->latest_change, change_from_json, error) &&
         optional_member(doc, "baseline_change", &out->baseline_change, change_from_json, error) &&
         optional_member(doc, "step", &out->step, step_from_json, error) &&
         optional_member(doc, "trend", &out->trend, trend_from_json, error) &&
         optional_member(
             doc, "thermal", &out->thermal,
             [](const json& d, ThermalModel* m, std::string* e) { return from_json(d, m, e); },
             error) &&
         optional_member(doc, "alignment", &out->alignment, alignment_drift_from_json, error);
}

json to_json(const DriftSeriesPoint& p) {
  json point = {{"batch_id", p.batch_id},
                {"recorded_at", format_rfc3339(p.recorded_at_us)},
                {"offset", vec(p.offset)},
                {"radii", vec(p.radii)},
                {"field_strength", p.field_strength},
                {"rmse", p.rmse},
                {"temperature_c", optional_number(p.temperature_c)},
                {"offset_std", vec(p.offset_std)},
                {"radii_std", vec(p.radii_std)},
                {"unit", std::string(to_string(p.unit))}};
  if (p.alignment) point["alignment"] = to_json(*p.alignment);
  return point;
}

bool from_json(const json& doc, DriftSeriesPoint* out, std::string* error) {
  ObjectReader r(doc, error);
  r.integer("batch_id", &out->batch_id);
  r.time("recorded_at", &out->recorded_at_us);
  r.vec3("offset", &out->offset);
  r.vec3("radii", &out->radii);
  r.number("field_strength", &out->field_strength);
  r.number_or_nan("rmse", &out->rmse);
  r.number("temperature_c", &out->temperature_c);
  r.vec3("offset_std", &out->offset_std);
  r.vec3("radii_std", &out->radii_std);
  r.unit("unit", &out->unit);
  return r.ok() && read_alignment_summary(doc, &out->alignment, error);
}

json to_json(const DriftAnswer& a) {
  json body = to_json(a.report);
  body["device_id"] = a.device_id;
  body["series"] = array_of(a.series);
  body["left_out_batch_ids"] = a.left_out_batch_ids;
  return body;
}

bool from_json(const json& doc, DriftAnswer* out, std::string* error) {
  if (!from_json(doc, &out->report, error)) return false;
  ObjectReader r(doc, error);
  r.string("device_id", &out->device_id);
  r.array("series", &out->series);
  out->left_out_batch_ids.clear();
  auto ids = doc.find("left_out_batch_ids");
  if (r.ok() && ids != doc.end()) {
    bool good = ids->is_array();
    for (std::size_t i = 0; good && i < ids->size(); ++i) good = (*ids)[i].is_number_integer();
    if (!good) r.fail("'left_out_batch_ids' must be an array of batch ids");
    for (std::size_t i = 0; good && i < ids->size(); ++i)
      out->left_out_batch_ids.push_back((*ids)[i].get<int64_t>());
  }
  return r.ok();
}

// ---- thermal ------------------------------------------------------------------------------------

json to_json(const ThermalModel& m) {
  return {{"identified", m.identified},
          {"reason", m.reason},
          {"unit", std::string(to_string(m.unit))},
          {"order", m.order},
          {"reference_c", m.reference_c},
          {"coefficients", vec_list(m.coefficients)},
          {"coefficients_std", vec_list(m.coefficients_std)},
          {"range_c", json::array({m.range_c[0], m.range_c[1]})},
          {"calibrations", m.calibrations},
          {"without_temperature", m.without_temperature},
          {"left_out_units", m.left_out_units},
          {"residual_rms", vec(m.residual_rms)},
          {"scatter", scatter_json(m.scatter)},
          {"coefficient_cov", m.coefficient_cov},
          {"bic", m.bic}};  // NaN (an order the span-and-count rule forbade) is written as null
}

bool from_json(const json& doc, ThermalModel* out, std::string* error) {
  ObjectReader r(doc, error);
  r.boolean("identified", &out->identified);
  r.string("reason", &out->reason);
  r.unit("unit", &out->unit);
  int64_t order = 0, calibrations = 0, without = 0, left_out = 0;
  r.integer("order", &order);
  r.number("reference_c", &out->reference_c);
  r.integer("calibrations", &calibrations);
  r.integer("without_temperature", &without);
  r.integer("left_out_units", &left_out);
  r.vec3("residual_rms", &out->residual_rms);
  if (!r.ok()) return false;
  if (order < 0 || order > kMaxThermalOrder) {
    *error = "'order' must be 0 to " + std::to_string(kMaxThermalOrder);
    return false;
  }
  out->order = static_cast<int>(order);
  out->calibrations = static_cast<std::size_t>(std::max<int64_t>(calibrations, 0));
  out->without_temperature = static_cast<std::size_t>(std::max<int64_t>(without, 0));
  out->left_out_units = static_cast<std::size_t>(std::max<int64_t>(left_out, 0));
  auto range = doc.find("range_c");
  if (range == doc.end() || !range->is_array() || range->size() != 2 || !(*range)[0].is_number() ||
      !(*range)[1].is_number()) {
    *error = "'range_c' must be [lowest, highest]";
    return false;
  }
  out->range_c = {(*range)[0].get<double>(), (*range)[1].get<double>()};
  if (!vec_list_from_json(doc, "coefficients", &out->coefficients, error) ||
      !vec_list_from_json(doc, "coefficients_std", &out->coefficients_std, error) ||
      !numbers_or_nan_from_json(doc, "bic", &out->bic, error))
    return false;
  const auto cov = doc.find("coefficient_cov");
  bool cov_good = cov != doc.end() && cov->is_array() && cov->size() == 3;
  for (std::size_t a = 0; cov_good && a < 3; ++a) {
    std::string ignored;
    cov_good =
        numbers_or_nan_from_json(json{{"c", (*cov)[a]}}, "c", &out->coefficient_cov[a], &ignored);
  }
  if (!cov_good) {
    *error = "'coefficient_cov' must be three arrays of numbers";
    return false;
  }
  auto scatter = doc.find("scatter");
  std::string inner;
  if (scatter == doc.end() || !scatter_from_json(*scatter, &out->scatter, &inner)) {
    *error = "'scatter': " + (inner.empty() ? std::string("missing") : inner);
    return false;
  }
  return true;
}

json to_json(const ThermalAnswer& a) {
  json body = to_json(a.model);
  body["device_id"] = a.device_id;
  return body;
}

bool from_json(const json& doc, ThermalAnswer* out, std::string* error) {
  if (!from_json(doc, &out->model, error)) return false;
  ObjectReader r(doc, error);
  r.string("device_id", &out->device_id);
  return r.ok();
}

// ---- suits --------------------------------------------------------------------------------------

json to_json(const SuitBody& s) {
  json members = json::array();
  for (const SuitMember& m : s.devices)
    members.push_back({{"device_id", m.device_id}, {"name", m.name}});
  return {{"suit_id", s.suit_id},
          {"devices", std::move(members)},
          {"updated_at", optional_time(s.updated_at_us)}};
}

bool from_json(const json& doc, SuitBody* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("suit_id", &out->suit_id);
  r.time("updated_at", &out->updated_at_us);
  if (!r.ok()) return false;
  out->devices.clear();
  const json& members = doc.contains("devices") ? doc["devices"] : json();
  if (!members.is_array()) {
    *error = "'devices' must be an array";
    return false;
  }
  for (const json& m : members) {
    ObjectReader member(m, error);
    SuitMember& added = out->devices.emplace_back();
    member.string("device_id", &added.device_id);
    std::optional<std::string> name;
    member.string("name", &name);
    added.name = name.value_or("");
    if (!member.ok()) return false;
  }
  return true;
}

json to_json(const SuitList& l) { return {{"suits", array_of(l.suits)}}; }

bool from_json(const json& doc, SuitList* out, std::string* error) {
  ObjectReader r(doc, error);
  r.array("suits", &out->suits);
  return r.ok();
}

json to_json(const SuitMemberCalibration& m) {
  json calibration = m.calibration ? to_json(*m.calibration, m.alignment) : json(nullptr);
  // One entry per uploaded sample: a suit of 64 members at the upload bounds would carry ~100 MB
  // of them. The member's own route (GET /v1/devices/{id}/calibration) keeps them.
  if (m.calibration && m.alignment) calibration["alignment"].erase("dip_residuals_deg");
  return {{"device_id", m.device_id},
          {"name", m.name},
          {"ready", m.ready},
          {"reason", optional_string(m.reason)},
          {"batch_id", optional_integer(m.batch_id)},
          {"recorded_at", optional_time(m.recorded_at_us)},
          {"temperature_c", optional_number(m.temperature_c)},
          {"calibration", std::move(calibration)}};
}

bool from_json(const json& doc, SuitMemberCalibration* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("device_id", &out->device_id);
  std::optional<std::string> name;
  r.string("name", &name);
  out->name = name.value_or("");
  r.boolean("ready", &out->ready);
  r.string("reason", &out->reason);
  r.integer("batch_id", &out->batch_id);
  r.time("recorded_at", &out->recorded_at_us);
  r.number("temperature_c", &out->temperature_c);
  r.object("calibration", &out->calibration);
  if (!r.ok()) return false;
  const auto calibration = doc.find("calibration");
  return calibration == doc.end() || alignment_of_document(*calibration, &out->alignment, error);
}

json to_json(const SuitCalibration& s) {
  return {{"suit_id", s.suit_id},
          {"ready", s.ready},
          {"devices", array_of(s.devices)},
          {"not_ready", array_of(s.not_ready)}};
}

bool from_json(const json& doc, SuitCalibration* out, std::string* error) {
  ObjectReader r(doc, error);
  r.string("suit_id", &out->suit_id);
  r.boolean("ready", &out->ready);
  r.array("devices", &out->devices);
  r.array("not_ready", &out->not_ready);
  return r.ok();
}

}  // namespace magcal::wire
