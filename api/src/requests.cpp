// requests.cpp — body and query parsing for the routes (see requests.hpp for the decisions).
#include "magcal/api/requests.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "magcal/wire.hpp"

namespace magcal::api {
namespace {

using nlohmann::json;

std::string lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// The media type of a Content-Type / Accept element, lower case, without parameters.
std::string media_type(std::string_view value) {
  return lower(trim(value.substr(0, value.find(';'))));
}

Problem bad_parameter(std::string detail) { return {400, "invalid-parameter", std::move(detail)}; }

std::optional<Problem> check_temperature(double t) {
  if (!std::isfinite(t) || std::fabs(t) > kMaxAbsTemperatureC)
    return bad_parameter("temperature_c must be a finite number of degrees Celsius");
  return std::nullopt;
}

std::optional<Problem> check_reference_field(double f) {
  if (!std::isfinite(f) || f <= 0.0) return bad_parameter("reference_field must be a positive number");
  return std::nullopt;
}

// Unit and model: shared by the JSON and CSV forms.
std::optional<Problem> read_unit(std::string_view text, Unit* out) {
  std::optional<Unit> u = parse_unit(text);
  if (!u) return Problem{400, "unknown-unit", "unknown unit; use one of uT, nT, mG, G, counts"};
  *out = *u;
  return std::nullopt;
}

std::optional<Problem> read_model(std::string_view text, Model* out) {
  std::optional<Model> m = parse_model(text);
  if (!m) return Problem{400, "unknown-model", "unknown model; use one of auto, offset, diagonal, full"};
  *out = *m;
  return std::nullopt;
}

std::optional<Problem> read_recorded_at(std::string_view text, std::optional<int64_t>* out) {
  std::optional<int64_t> t = wire::parse_rfc3339(text);
  if (!t) return bad_parameter("recorded_at must be an RFC 3339 date-time such as 2026-12-14T03:00:00Z");
  *out = t;
  return std::nullopt;
}

std::variant<SampleInput, Problem> finish(SampleInput input) {
  if (input.samples.size() > kMaxSamplesPerBatch)
    return Problem{413, "payload-too-large",
                   "at most " + std::to_string(kMaxSamplesPerBatch) + " samples per batch"};
  return input;
}

std::variant<SampleInput, Problem> from_csv(std::string_view body, const Query& query, bool batch_fields) {
  SampleInput input;
  input.kind = BodyKind::csv;
  if (auto v = query_value(query, "unit"))
    if (auto p = read_unit(*v, &input.unit)) return *p;
  if (auto v = query_value(query, "model"))
    if (auto p = read_model(*v, &input.model)) return *p;
  auto ref = query_number(query, "reference_field");
  if (auto* p = std::get_if<Problem>(&ref)) return *p;
  if (auto* v = std::get_if<double>(&ref)) {
    if (auto p = check_reference_field(*v)) return *p;
    input.reference_field = *v;
  }
  if (batch_fields) {
    if (auto v = query_value(query, "recorded_at"))
      if (auto p = read_recorded_at(*v, &input.recorded_at_us)) return *p;
    auto t = query_number(query, "temperature_c");
    if (auto* p = std::get_if<Problem>(&t)) return *p;
    if (auto* v = std::get_if<double>(&t)) {
      if (auto p = check_temperature(*v)) return *p;
      input.temperature_c = *v;
    }
  }
  auto parsed = wire::samples_from_csv(body, kMaxSamplesPerBatch);
  if (auto* e = std::get_if<wire::ParseError>(&parsed)) {
    const int status = e->type == "invalid-samples" ? 422 : e->type == "payload-too-large" ? 413 : 400;
    return Problem{status, e->type, e->detail};
  }
  input.samples = std::move(std::get<std::vector<Vec3>>(parsed));
  return finish(std::move(input));
}

}  // namespace

std::optional<BodyKind> body_kind(std::string_view content_type) {
  const std::string type = media_type(content_type);
  if (type == "application/json") return BodyKind::json;
  if (type == "text/csv") return BodyKind::csv;
  return std::nullopt;
}

std::variant<nlohmann::json, Problem> parse_json_body(std::string_view body) {
  bool too_deep = false;
  json::parser_callback_t depth_guard = [&too_deep](int depth, json::parse_event_t, json&) {
    if (depth > kMaxJsonDepth) too_deep = true;
    return true;
  };
  json doc = json::parse(body.begin(), body.end(), depth_guard, /*allow_exceptions=*/false);
  if (too_deep)
    return Problem{400, "malformed-body", "JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels"};
  if (doc.is_discarded())
    return Problem{400, "malformed-body", "the body is not valid JSON (NaN and Infinity are not JSON numbers)"};
  return doc;
}

namespace {

// Every member but "samples": unit, model, reference_field and (batch_fields) recorded_at,
// temperature_c, meta. Fills *out, starting from `defaults`.
std::optional<Problem> read_fields(const json& object, bool batch_fields, const SampleInput& defaults,
                                   SampleInput* out) {
  SampleInput& input = *out;
  input.unit = defaults.unit;
  input.model = defaults.model;
  input.reference_field = defaults.reference_field;
  input.recorded_at_us = defaults.recorded_at_us;
  input.temperature_c = defaults.temperature_c;
  input.meta_json = defaults.meta_json;
  input.kind = BodyKind::json;

  auto it = object.find("unit");
  if (it != object.end() && !it->is_null()) {
    if (!it->is_string()) return Problem{400, "unknown-unit", "'unit' must be a string: uT, nT, mG, G or counts"};
    if (auto p = read_unit(it->get_ref<const std::string&>(), &input.unit)) return *p;
  }
  it = object.find("model");
  if (it != object.end() && !it->is_null()) {
    if (!it->is_string()) return Problem{400, "unknown-model", "'model' must be a string: auto, offset, diagonal or full"};
    if (auto p = read_model(it->get_ref<const std::string&>(), &input.model)) return *p;
  }
  it = object.find("reference_field");
  if (it != object.end() && !it->is_null()) {
    if (!it->is_number()) return bad_parameter("'reference_field' must be a number");
    if (auto p = check_reference_field(it->get<double>())) return *p;
    input.reference_field = it->get<double>();
  }
  if (batch_fields) {
    it = object.find("recorded_at");
    if (it != object.end() && !it->is_null()) {
      if (!it->is_string()) return bad_parameter("'recorded_at' must be an RFC 3339 string");
      if (auto p = read_recorded_at(it->get_ref<const std::string&>(), &input.recorded_at_us)) return *p;
    }
    it = object.find("temperature_c");
    if (it != object.end() && !it->is_null()) {
      if (!it->is_number()) return bad_parameter("'temperature_c' must be a number");
      if (auto p = check_temperature(it->get<double>())) return *p;
      input.temperature_c = it->get<double>();
    }
    it = object.find("meta");
    if (it != object.end() && !it->is_null()) {
      if (!it->is_object()) return bad_parameter("'meta' must be a JSON object");
      input.meta_json = it->dump(-1, ' ', false, json::error_handler_t::replace);
    }
  }
  return std::nullopt;
}

}  // namespace

std::variant<SampleInput, Problem> sample_input_from_json(const json& object, bool batch_fields,
                                                          const SampleInput& defaults) {
  if (!object.is_object()) return Problem{400, "malformed-body", "the body must be a JSON object"};
  SampleInput input;
  if (auto p = read_fields(object, batch_fields, defaults, &input)) return *p;
  auto it = object.find("samples");
  if (it == object.end()) return Problem{400, "malformed-body", "missing 'samples': an array of [x, y, z] arrays"};
  if (it->is_array() && it->size() > kMaxSamplesPerBatch)
    return Problem{413, "payload-too-large", "at most " + std::to_string(kMaxSamplesPerBatch) + " samples per batch"};
  auto parsed = wire::samples_from_json(*it);
  if (auto* e = std::get_if<wire::ParseError>(&parsed))
    return Problem{e->type == "invalid-samples" ? 422 : 400, e->type, e->detail};
  input.samples = std::move(std::get<std::vector<Vec3>>(parsed));
  return finish(std::move(input));
}

namespace {

// SAX reader of a JSON fit/upload body. The "samples" array goes straight into a vector<Vec3>:
// the DOM would allocate a node per number (4 per sample) and costs most of the parse of a
// 1,000-sample batch. Every other top-level member is built as a small DOM (`rest`) and read
// by read_fields(), so both paths apply the same rules. Parsing stops at the first problem of
// ours (`problem`); a syntax error leaves `problem` empty (→ malformed-body).
class SampleSax final : public json::json_sax_t {
 public:
  json rest = json::object();
  std::vector<Vec3> samples;
  bool saw_samples = false;
  std::optional<Problem> problem;

  bool null() override { return scalar(nullptr, false, 0); }
  bool boolean(bool v) override { return scalar(v, false, 0); }
  bool number_integer(number_integer_t v) override { return scalar(v, true, static_cast<double>(v)); }
  bool number_unsigned(number_unsigned_t v) override { return scalar(v, true, static_cast<double>(v)); }
  bool number_float(number_float_t v, const string_t&) override { return scalar(v, true, v); }
  bool string(string_t& v) override { return scalar(std::move(v), false, 0); }
  bool binary(binary_t& v) override { return scalar(json::binary(std::move(v)), false, 0); }

  bool start_object(std::size_t) override {
    if (!deeper()) return false;
    if (depth_ == 1) return true;  // the root object
    if (in_samples_) return sample_shape_error();
    return add(json::object());
  }
  bool end_object() override {
    if (depth_-- > 1) stack_.pop_back();
    return true;
  }
  bool start_array(std::size_t n) override {
    if (!deeper()) return false;
    if (depth_ == 1) return fail({400, "malformed-body", "the body must be a JSON object"});
    if (depth_ == 2 && key_ == "samples") {
      in_samples_ = saw_samples = true;
      samples.clear();
      if (n != std::size_t(-1)) samples.reserve(std::min(n, kMaxSamplesPerBatch));
      return true;
    }
    if (in_samples_ && depth_ == 3) {
      row_size_ = 0;
      return true;
    }
    if (in_samples_) return sample_shape_error();
    return add(json::array());
  }
  bool end_array() override {
    const int depth = depth_--;
    if (in_samples_ && depth == 3) {
      if (row_size_ != 3) return sample_shape_error();
      if (samples.size() >= kMaxSamplesPerBatch)
        return fail({413, "payload-too-large", "at most " + std::to_string(kMaxSamplesPerBatch) + " samples per batch"});
      samples.push_back(row_);
      return true;
    }
    if (in_samples_ && depth == 2) {
      in_samples_ = false;
      return true;
    }
    stack_.pop_back();
    return true;
  }
  bool key(string_t& k) override {
    if (depth_ == 1) key_ = k;
    else pending_key_ = k;
    return true;
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override { return false; }

 private:
  bool fail(Problem p) {
    problem = std::move(p);
    return false;
  }
  bool deeper() {
    if (++depth_ > kMaxJsonDepth + 1)
      return fail({400, "malformed-body", "JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels"});
    return true;
  }
  bool sample_shape_error() {
    return fail({422, "invalid-samples", "sample " + std::to_string(samples.size()) + " is not an array of 3 numbers"});
  }
  bool scalar(json value, bool is_number, double number) {
    if (depth_ == 0) return fail({400, "malformed-body", "the body must be a JSON object"});
    if (in_samples_) {
      if (depth_ == 2) return sample_shape_error();
      if (!is_number) {
        return fail({422, "invalid-samples", "sample " + std::to_string(samples.size()) + " has a non-number " +
                                                 std::string(row_size_ == 0 ? "x" : row_size_ == 1 ? "y" : "z")});
      }
      if (row_size_ >= 3) return sample_shape_error();
      if (!std::isfinite(number))
        return fail({422, "invalid-samples", "sample " + std::to_string(samples.size()) + " has a non-finite value"});
      row_[row_size_++] = number;
      return true;
    }
    return add(std::move(value));
  }
  // Inserts a value into the member being built (root level: rest[key_]); containers become the
  // new insertion point. Pointers stay valid: a parent array only grows after its child is done.
  bool add(json value) {
    json* slot;
    if (stack_.empty()) {
      slot = &(rest[key_] = std::move(value));
    } else if (stack_.back()->is_object()) {
      slot = &((*stack_.back())[pending_key_] = std::move(value));
    } else {
      stack_.back()->push_back(std::move(value));
      slot = &stack_.back()->back();
    }
    if (slot->is_structured()) stack_.push_back(slot);
    return true;
  }

  int depth_ = 0;
  bool in_samples_ = false;
  Vec3 row_{};
  std::size_t row_size_ = 0;
  std::string key_, pending_key_;
  std::vector<json*> stack_;
};

}  // namespace

std::variant<SampleInput, Problem> parse_sample_body(BodyKind kind, std::string_view body,
                                                     const Query& query, bool batch_fields) {
  if (kind == BodyKind::csv) return from_csv(body, query, batch_fields);
  SampleSax sax;
  const bool parsed = json::sax_parse(body.begin(), body.end(), &sax);
  if (sax.problem) return *sax.problem;
  if (!parsed)
    return Problem{400, "malformed-body", "the body is not valid JSON (NaN and Infinity are not JSON numbers)"};
  SampleInput input;
  if (auto p = read_fields(sax.rest, batch_fields, SampleInput{}, &input)) return *p;
  if (!sax.saw_samples) {
    return Problem{400, "malformed-body", sax.rest.contains("samples") ? "'samples' must be an array of [x, y, z] arrays"
                                                                     : "missing 'samples': an array of [x, y, z] arrays"};
  }
  input.samples = std::move(sax.samples);
  return finish(std::move(input));
}

std::optional<std::string> query_value(const Query& query, std::string_view name) {
  auto it = query.find(std::string(name));
  if (it == query.end()) return std::nullopt;
  return it->second;
}

std::optional<double> parse_number(std::string_view text) {
  if (text.empty()) return std::nullopt;
  double v = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<int64_t> parse_integer(std::string_view text) {
  if (text.empty()) return std::nullopt;
  int64_t v = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || ptr != text.data() + text.size()) return std::nullopt;
  return v;
}

std::variant<std::monostate, int64_t, Problem> query_time(const Query& query, std::string_view name) {
  auto v = query_value(query, name);
  if (!v) return std::monostate{};
  auto t = wire::parse_rfc3339(*v);
  if (!t) return bad_parameter(std::string(name) + " must be an RFC 3339 date-time such as 2026-12-14T03:00:00Z");
  return *t;
}

std::variant<std::monostate, double, Problem> query_number(const Query& query, std::string_view name) {
  auto v = query_value(query, name);
  if (!v) return std::monostate{};
  auto n = parse_number(*v);
  if (!n) return bad_parameter(std::string(name) + " must be a finite decimal number");
  return *n;
}

std::variant<std::monostate, int64_t, Problem> query_integer(const Query& query, std::string_view name,
                                                             int64_t min, int64_t max) {
  auto v = query_value(query, name);
  if (!v) return std::monostate{};
  auto n = parse_integer(*v);
  if (!n || *n < min || *n > max)
    return bad_parameter(std::string(name) + " must be an integer from " + std::to_string(min) + " to " +
                         std::to_string(max));
  return *n;
}

std::optional<std::size_t> negotiate(std::string_view accept, const std::vector<std::string_view>& offered) {
  if (offered.empty()) return std::nullopt;
  if (trim(accept).empty()) return 0;
  std::optional<std::size_t> best;
  double best_q = 0.0;
  int best_specificity = -1;
  std::size_t pos = 0;
  while (pos <= accept.size()) {
    std::size_t end = accept.find(',', pos);
    if (end == std::string_view::npos) end = accept.size();
    std::string_view element = accept.substr(pos, end - pos);
    pos = end + 1;
    const std::string type = media_type(element);
    double q = 1.0;
    std::size_t qpos = lower(element).find("q=");
    if (qpos != std::string::npos) {
      std::string_view qtext = trim(element.substr(qpos + 2));
      qtext = qtext.substr(0, qtext.find(';'));
      q = parse_number(trim(qtext)).value_or(0.0);
    }
    if (q <= 0.0 || type.empty()) continue;
    for (std::size_t i = 0; i < offered.size(); ++i) {
      const std::string_view o = offered[i];
      int specificity = -1;
      if (type == o) specificity = 2;
      else if (type == "*/*") specificity = 0;
      else if (type.size() > 2 && type.substr(type.size() - 2) == "/*" &&
               o.substr(0, type.size() - 1) == std::string_view(type).substr(0, type.size() - 1))
        specificity = 1;
      if (specificity < 0) continue;
      // Higher q wins; at equal q the more specific range wins; then the server's order.
      if (q > best_q || (q == best_q && specificity > best_specificity) ||
          (q == best_q && specificity == best_specificity && best && i < *best)) {
        best = i;
        best_q = q;
        best_specificity = specificity;
      }
    }
    if (end == accept.size()) break;
  }
  return best;
}

bool etag_matches(std::string_view if_none_match, std::string_view etag) {
  if (trim(if_none_match) == "*") return true;
  std::size_t pos = 0;
  while (pos < if_none_match.size()) {
    std::size_t end = if_none_match.find(',', pos);
    if (end == std::string_view::npos) end = if_none_match.size();
    std::string_view tag = trim(if_none_match.substr(pos, end - pos));
    if (tag.size() > 2 && tag.substr(0, 2) == "W/") tag.remove_prefix(2);
    if (tag == etag) return true;
    pos = end + 1;
  }
  return false;
}

std::string strong_etag(std::string_view body) {
  // FNV-1a, 64 bit: fast, and collisions between two versions of one device's answer are
  // vanishingly unlikely (2⁻⁶⁴ per pair); an ETag only has to tell versions apart.
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : body) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  char buf[24];
  std::snprintf(buf, sizeof buf, "\"%016llx\"", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace magcal::api
