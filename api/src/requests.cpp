// requests.cpp — body and query parsing for the routes (see requests.hpp for the decisions).
#include "magcal/api/requests.hpp"

#include <algorithm>
#include <cassert>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "magcal/wire.hpp"
#include "magcal/wire/responses.hpp"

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
  if (!std::isfinite(t) || t < kMinTemperatureC || t > kMaxTemperatureC)
    return bad_parameter(
        "temperature_c must be a number of degrees Celsius from -273.15 (absolute zero) to 1000");
  return std::nullopt;
}

std::optional<Problem> check_reference_field(double f) {
  if (!std::isfinite(f) || f <= 0.0)
    return bad_parameter("reference_field must be a positive number");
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
  if (!m)
    return Problem{400, "unknown-model", "unknown model; use one of auto, offset, diagonal, full"};
  *out = *m;
  return std::nullopt;
}

// A query string decodes an unescaped '+' to a space, so "…T03:00:00+01:00" arrives as
// "…T03:00:00 01:00". Returns the sentence telling the client to write %2B when the text has a
// space, "" otherwise.
std::string plus_sign_hint(std::string_view text) {
  if (text.find(' ') == std::string_view::npos) return "";
  return " (a '+' in a query string means a space: write the offset's '+' as %2B)";
}

int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// A recording time later than kMaxRecordedAtAheadSeconds past the server's clock is a mistake
// (a wrong year or unit), not clock skew: stored, it would stay "current" until that time came.
std::optional<Problem> read_recorded_at(std::string_view text, std::optional<int64_t>* out) {
  std::optional<int64_t> t = wire::parse_rfc3339(text);
  if (!t)
    return bad_parameter("recorded_at must be an RFC 3339 date-time such as 2026-12-14T03:00:00Z" +
                         plus_sign_hint(text));
  const int64_t latest_us = now_us() + kMaxRecordedAtAheadSeconds * 1'000'000;
  if (*t > latest_us)
    return Problem{422,
                   "recorded-at-in-future",  // no clock reading: the same input, the same words
                   "recorded_at " + std::string(text) + " is more than " +
                       std::to_string(kMaxRecordedAtAheadSeconds / 3600) +
                       " h after the server's clock; check the date and the time zone"};
  *out = t;
  return std::nullopt;
}

std::optional<Problem> read_accel_convention(std::string_view text, AccelConvention* out) {
  std::optional<AccelConvention> c = parse_accel_convention(text);
  if (!c)
    return bad_parameter(
        "accel_convention must be specific_force (the accelerometer reads +1 g on the axis "
        "pointing up at rest) or gravity (it reads -1 g up)");
  *out = *c;
  return std::nullopt;
}

Problem too_many_samples() {
  return {413, "payload-too-large",
          "at most " + std::to_string(kMaxSamplesPerBatch) + " samples per batch"};
}

std::variant<SampleInput, Problem> finish(SampleInput input) {
  if (input.samples.size() > kMaxSamplesPerBatch) return too_many_samples();
  return input;
}

// A JSON body's "accel", when given, has one row per sample (an empty array for non-empty samples
// is a mismatch too, not "no accelerometer").
std::optional<Problem> not_parallel(std::size_t accel_rows, std::size_t sample_rows) {
  if (accel_rows == sample_rows) return std::nullopt;
  return Problem{422, "invalid-samples",
                 "'accel' has " + std::to_string(accel_rows) + " rows and 'samples' " +
                     std::to_string(sample_rows) +
                     ": accelerometer samples must be parallel to the magnetometer's"};
}

std::variant<SampleInput, Problem> from_csv(std::string_view body, const Query& query,
                                            bool batch_fields) {
  SampleInput input;
  input.kind = BodyKind::csv;
  if (auto v = query_value(query, "unit"))
    if (auto p = read_unit(*v, &input.unit)) return *p;
  if (auto v = query_value(query, "model"))
    if (auto p = read_model(*v, &input.model)) return *p;
  if (auto v = query_value(query, "accel_convention"))
    if (auto p = read_accel_convention(*v, &input.accel_convention)) return *p;
  auto ref = query_number(query, "reference_field");
  if (auto* p = std::get_if<Problem>(&ref)) return *p;
  if (auto* v = std::get_if<double>(&ref)) {
    if (auto p = check_reference_field(*v)) return *p;
    input.reference_field = *v;
  }
  if (batch_fields) {
    if (auto v = query_value(query, "recorded_at"))
      if (auto p = read_recorded_at(*v, &input.recorded_at_us)) return *p;
    auto t = query_temperature(query);
    if (auto* p = std::get_if<Problem>(&t)) return *p;
    if (auto* v = std::get_if<double>(&t)) input.temperature_c = *v;
  }
  auto parsed = wire::recording_from_csv(body, kMaxSamplesPerBatch);
  if (auto* e = std::get_if<wire::ParseError>(&parsed)) return problem_from_parse_error(*e);
  wire::Recording& recording = std::get<wire::Recording>(parsed);
  input.samples = std::move(recording.magnetometer);
  input.accel = std::move(recording.accel);
  return finish(std::move(input));
}

// ---- the words for a malformed JSON body's numbers ------------------------------------------
// A body nlohmann refused is scanned once more, outside strings, for the first word that looks
// meant as a number but breaks RFC 8259's number grammar; the problem then names that mistake
// instead of a generic sentence. Only the error path pays for it.

bool is_ascii_digit(char c) { return c >= '0' && c <= '9'; }

bool is_word_char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '+' ||
         c == '-' || c == '.';
}

// -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?
bool is_json_number(std::string_view w) {
  std::size_t i = 0;
  auto digits = [&] {
    const std::size_t from = i;
    while (i < w.size() && w[i] >= '0' && w[i] <= '9') ++i;
    return i > from;
  };
  if (i < w.size() && w[i] == '-') ++i;
  if (i < w.size() && w[i] == '0')
    ++i;
  else if (!digits())
    return false;
  if (i < w.size() && w[i] == '.' && (++i, !digits())) return false;
  if (i < w.size() && (w[i] == 'e' || w[i] == 'E')) {
    ++i;
    if (i < w.size() && (w[i] == '+' || w[i] == '-')) ++i;
    if (!digits()) return false;
  }
  return i == w.size();
}

// What is wrong with `w` as a JSON number, or "" when it is not meant as one.
std::string number_mistake(std::string_view w) {
  std::string_view unsigned_w = w;
  if (!unsigned_w.empty() && (unsigned_w[0] == '-' || unsigned_w[0] == '+'))
    unsigned_w.remove_prefix(1);
  const std::string lowered = lower(unsigned_w);
  std::string quoted(1, '\'');  // appended, not "'" + …: GCC 12 warns falsely (-Wrestrict)
  quoted.append(w.substr(0, 24));
  quoted += '\'';
  if (lowered == "nan" || lowered == "infinity" || lowered == "inf")
    return quoted + ": NaN and Infinity are not JSON numbers";
  if (unsigned_w.empty() || !(is_ascii_digit(unsigned_w[0]) || unsigned_w[0] == '.'))
    return "";  // a word such as "True" or "samples": not meant as a number
  if (w[0] == '+') return quoted + ": a JSON number has no '+' sign";
  if (unsigned_w[0] == '.') return quoted + ": a JSON number needs a digit before the '.' (0.5)";
  if (unsigned_w.size() > 1 && unsigned_w[0] == '0' && is_ascii_digit(unsigned_w[1]))
    return quoted + ": a JSON number has no leading zeros";
  if (unsigned_w.find('.') != std::string_view::npos &&
      (unsigned_w.back() == '.' || unsigned_w.find(".e") != std::string_view::npos ||
       unsigned_w.find(".E") != std::string_view::npos))
    return quoted + ": a JSON number needs a digit after the '.' (5.0)";
  return quoted + " is not a JSON number";
}

// The first malformed number outside strings, explained; "" when there is none.
std::string explain_bad_numbers(std::string_view body) {
  std::size_t i = 0;
  while (i < body.size()) {
    const char c = body[i];
    if (c == '"') {
      for (++i; i < body.size() && body[i] != '"'; ++i)
        if (body[i] == '\\') ++i;
      ++i;
      continue;
    }
    if (!is_word_char(c)) {
      ++i;
      continue;
    }
    const std::size_t from = i;
    while (i < body.size() && is_word_char(body[i])) ++i;
    const std::string_view word = body.substr(from, i - from);
    if (word == "true" || word == "false" || word == "null" || is_json_number(word)) continue;
    if (std::string mistake = number_mistake(word); !mistake.empty()) return mistake;
  }
  return "";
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
    return Problem{400, "malformed-body",
                   "JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels"};
  if (doc.is_discarded()) {
    const std::string mistake = explain_bad_numbers(body);
    return Problem{400, "malformed-body",
                   "the body is not valid JSON" + (mistake.empty() ? "" : ": " + mistake)};
  }
  return doc;
}

namespace {

// Every member but "samples" and "accel": unit, model, reference_field, accel_convention and
// (batch_fields) recorded_at, temperature_c, meta. Fills *out, starting from `defaults`.
std::optional<Problem> read_fields(const json& object, bool batch_fields,
                                   const SampleInput& defaults, SampleInput* out) {
  SampleInput& input = *out;
  input.unit = defaults.unit;
  input.model = defaults.model;
  input.reference_field = defaults.reference_field;
  input.recorded_at_us = defaults.recorded_at_us;
  input.temperature_c = defaults.temperature_c;
  input.meta_json = defaults.meta_json;
  input.accel_convention = defaults.accel_convention;
  input.kind = BodyKind::json;

  auto it = object.find("unit");
  if (it != object.end() && !it->is_null()) {
    if (!it->is_string())
      return Problem{400, "unknown-unit", "'unit' must be a string: uT, nT, mG, G or counts"};
    if (auto p = read_unit(it->get_ref<const std::string&>(), &input.unit)) return *p;
  }
  it = object.find("model");
  if (it != object.end() && !it->is_null()) {
    if (!it->is_string())
      return Problem{400, "unknown-model",
                     "'model' must be a string: auto, offset, diagonal or full"};
    if (auto p = read_model(it->get_ref<const std::string&>(), &input.model)) return *p;
  }
  it = object.find("reference_field");
  if (it != object.end() && !it->is_null()) {
    if (!it->is_number()) return bad_parameter("'reference_field' must be a number");
    if (auto p = check_reference_field(it->get<double>())) return *p;
    input.reference_field = it->get<double>();
  }
  it = object.find("accel_convention");
  if (it != object.end() && !it->is_null()) {
    if (!it->is_string()) return bad_parameter("'accel_convention' must be a string");
    if (auto p = read_accel_convention(it->get_ref<const std::string&>(), &input.accel_convention))
      return *p;
  }
  if (batch_fields) {
    it = object.find("recorded_at");
    if (it != object.end() && !it->is_null()) {
      if (!it->is_string()) return bad_parameter("'recorded_at' must be an RFC 3339 string");
      if (auto p = read_recorded_at(it->get_ref<const std::string&>(), &input.recorded_at_us))
        return *p;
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
  if (it == object.end())
    return Problem{400, "malformed-body", "missing 'samples': an array of [x, y, z] arrays"};
  if (it->is_array() && it->size() > kMaxSamplesPerBatch) return too_many_samples();
  auto parsed = wire::samples_from_json(*it);
  if (auto* e = std::get_if<wire::ParseError>(&parsed)) return problem_from_parse_error(*e);
  input.samples = std::move(std::get<std::vector<Vec3>>(parsed));
  it = object.find("accel");
  if (it != object.end() && !it->is_null()) {
    if (it->is_array() && it->size() > kMaxSamplesPerBatch) return too_many_samples();
    auto accel = wire::accel_from_json(*it);
    if (auto* e = std::get_if<wire::ParseError>(&accel)) return problem_from_parse_error(*e);
    input.accel = std::move(std::get<std::vector<Vec3>>(accel));
    if (auto p = not_parallel(input.accel.size(), input.samples.size())) return *p;
  }
  return finish(std::move(input));
}

namespace {

// ---------------------------------------------------------------------------------------------
// The fast reader of a JSON fit/upload body.
//
// Why: the exact path (parse_json_body, then sample_input_from_json) builds a DOM node per number
// — four per sample — runs the std::function depth guard on every token and converts each number
// with strtod, which for the 17-digit doubles clients send costs most of a 1,000-sample request.
//
// What it does: one forward pass over the body, accepting only a strict subset of JSON:
//   * a top-level object (optional JSON whitespace around every token, no BOM);
//   * member names of printable ASCII without escapes, each name at most once;
//   * "samples" and "accel": arrays of [x, y, z] rows whose entries are JSON numbers, each checked
//     against the JSON number grammar (RFC 8259's number grammar) before std::from_chars converts
//     it;
//   * any other member: its value's extent is found by bracket/string matching (nesting at most
//     kFastMemberDepth) and that text alone is parsed by nlohmann into the same json value the
//     DOM would hold, so read_fields() applies the very same rules to it. The two places where
//     nlohmann reads a text alone differently from the same bytes inside a body are excluded:
//     a leading BOM (skipped at the start of a text) and a NUL byte (taken for end of input).
// Anything else — a syntax error, a non-number or a short row in samples, a number that
// from_chars cannot take exactly (overflow such as 1e999, or an underflow to zero, which strtod
// accepts), a duplicate name, an escaped name, missing samples — is not decided here: the reader
// declines and the caller runs the exact path, so every rejection and every unusual body gets
// the exact path's answer (the suit routes use that path too). The reader only ever produces
// answers the exact path would produce for the same bytes:
//   * numbers: from_chars (GCC 12: fast_float) and glibc strtod both round correctly to nearest,
//     so a grammar-valid number that from_chars converts without error is the same double bit for
//     bit. nlohmann reads a number without '.' or exponent as an integer when it fits 64 bits and
//     converts it to double later (also correctly rounded); the one visible difference is "-0",
//     which as the integer 0 becomes +0.0 — reproduced.
//   * depth: rows sit 3 levels down and other members at most 1 + kFastMemberDepth, below
//     kMaxJsonDepth, so the exact path's depth problem can never apply to a body read here.
//   * answers: read_fields() on the other members (same function, same json values), then 413
//     when there are more than kMaxSamplesPerBatch rows, then the samples, then 413 for accel
//     rows and the parallel-rows rule — the order of sample_input_from_json. Rows past the limit
//     are checked but not stored (the answer is 413).
// tests/api/json_body_diff_test.cpp checks fast against exact for many bodies.
// ---------------------------------------------------------------------------------------------

// Deepest nesting of a non-samples member value the fast reader takes (e.g. meta {"a":[…]} = 2).
// Half of kMaxJsonDepth: far above real meta objects, far below the limit, so no body read here
// is one the depth guard would refuse.
constexpr int kFastMemberDepth = kMaxJsonDepth / 2;
static_assert(1 + kFastMemberDepth < kMaxJsonDepth,
              "fast-read members must stay inside the depth limit");

// Rows of one array member ("samples", "accel").
struct FastRows {
  std::vector<Vec3> values;  // at most kMaxSamplesPerBatch rows
  std::size_t rows = 0;      // rows seen (may exceed kMaxSamplesPerBatch)
};

// What the fast reader collected from a body it accepted.
struct FastBody {
  json rest = json::object();  // every top-level member but "samples" and "accel"
  FastRows samples;
  std::optional<FastRows> accel;  // when the body has "accel" (not null)
};

class FastReader {
 public:
  explicit FastReader(std::string_view body) : p_(body.data()), end_(body.data() + body.size()) {}

  // Takes the reader's body; returns true with *out filled when the body is inside the subset
  // above, false (nothing to use in *out) when the exact path must decide.
  bool read(FastBody* out) {
    skip_space();
    if (!take('{')) return false;
    bool saw_samples = false;
    do {
      skip_space();
      std::string_view name;
      if (!read_name(&name)) return false;
      skip_space();
      if (!take(':')) return false;
      skip_space();
      if (name == "samples") {
        if (saw_samples || !read_rows(&out->samples)) return false;
        saw_samples = true;
      } else if (name == "accel") {  // null or a non-array: the exact path decides
        if (out->accel || p_ == end_ || *p_ != '[') return false;
        out->accel.emplace();
        if (!read_rows(&*out->accel)) return false;
      } else {
        json value;
        if (out->rest.contains(name) || !read_member_value(&value)) return false;
        out->rest.emplace(std::string(name), std::move(value));
      }
      skip_space();
    } while (take(','));
    if (!take('}')) return false;
    skip_space();
    return saw_samples && p_ == end_;
  }

 private:
  static bool is_space(char c) { return c == ' ' || c == '\n' || c == '\r' || c == '\t'; }
  static bool is_digit(char c) { return c >= '0' && c <= '9'; }

  void skip_space() {
    while (p_ != end_ && is_space(*p_)) ++p_;
  }
  bool take(char c) {
    if (p_ == end_ || *p_ != c) return false;
    ++p_;
    return true;
  }
  void skip_digits() {
    while (p_ != end_ && is_digit(*p_)) ++p_;
  }

  // A member name: printable ASCII, no escapes (anything else is left to the exact path).
  bool read_name(std::string_view* name) {
    if (!take('"')) return false;
    const char* start = p_;
    while (p_ != end_ && *p_ != '"') {
      const auto c = static_cast<unsigned char>(*p_);
      if (c < 0x20 || c >= 0x80 || c == '\\') return false;
      ++p_;
    }
    *name = std::string_view(start, static_cast<std::size_t>(p_ - start));
    return take('"');
  }

  bool read_rows(FastRows* out) {
    if (!take('[')) return false;
    out->values.reserve(
        std::min(kMaxSamplesPerBatch, static_cast<std::size_t>(end_ - p_) / kBytesPerRowGuess));
    skip_space();
    if (take(']')) return true;
    do {
      skip_space();
      Vec3 row;
      if (!read_row(&row)) return false;
      if (out->rows++ < kMaxSamplesPerBatch) out->values.push_back(row);
      skip_space();
    } while (take(','));
    return take(']');
  }
  // Typical bytes per rendered row ("[12.345678901234567,-3.2109876543210987,45.67890123456789],"
  // ≈ 58): sizes the first reservation; a wrong guess only costs a regrowth.
  static constexpr std::size_t kBytesPerRowGuess = 48;

  bool read_row(Vec3* row) {
    if (!take('[')) return false;
    for (std::size_t k = 0; k < 3; ++k) {
      skip_space();
      if (!read_number(&(*row)[k])) return false;
      skip_space();
      if (!take(k < 2 ? ',' : ']')) return false;
    }
    return true;
  }

  // One JSON number: -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?, converted as nlohmann would.
  bool read_number(double* out) {
    const char* start = p_;
    take('-');
    if (take('0')) {
    } else if (p_ != end_ && is_digit(*p_)) {
      skip_digits();
    } else {
      return false;
    }
    bool integer = true;
    if (take('.')) {
      integer = false;
      if (p_ == end_ || !is_digit(*p_)) return false;
      skip_digits();
    }
    if (p_ != end_ && (*p_ == 'e' || *p_ == 'E')) {
      ++p_;
      integer = false;
      if (!take('+')) take('-');
      if (p_ == end_ || !is_digit(*p_)) return false;
      skip_digits();
    }
    const auto [ptr, ec] = std::from_chars(start, p_, *out);
    if (ec != std::errc() || ptr != p_) return false;  // out of range (1e999, 1e-400): exact path
    if (integer && *out == 0.0) *out = 0.0;            // "-0" is the integer 0 for nlohmann: +0.0
    return true;
  }

  // Any other member's value: find its extent, then let nlohmann parse exactly that text.
  bool read_member_value(json* value) {
    const char* start = p_;
    if (p_ == end_) return false;
    const char c = *p_;
    // Only what can begin a JSON value (nlohmann would skip a BOM at the start of the text).
    if (c == '{' || c == '[') {
      if (!skip_container()) return false;
    } else if (c == '"') {
      if (!skip_string()) return false;
    } else if (c == '-' || is_digit(c) || c == 't' || c == 'f' || c == 'n') {
      while (p_ != end_ && !is_space(*p_) && *p_ != ',' && *p_ != '}' && *p_ != ']') ++p_;
    } else {
      return false;
    }
    // nlohmann's lexer takes a NUL byte for the end of the input: in this text alone it would end
    // the value early, where in the whole body it is an error.
    const auto length = static_cast<std::size_t>(p_ - start);
    if (std::memchr(start, '\0', length) != nullptr) return false;
    *value = json::parse(start, p_, nullptr, /*allow_exceptions=*/false);
    return !value->is_discarded();
  }
  bool skip_string() {
    ++p_;  // the opening quote
    while (p_ != end_) {
      const char c = *p_++;
      if (c == '"') return true;
      if (c == '\\') {
        if (p_ == end_) return false;
        ++p_;
      }
    }
    return false;
  }
  // Brackets are counted, not matched: a mismatch makes the text invalid, which nlohmann reports.
  bool skip_container() {
    int depth = 0;
    do {
      const char c = *p_;
      if (c == '"') {
        if (!skip_string()) return false;
        continue;
      }
      if (c == '{' || c == '[') {
        if (++depth > kFastMemberDepth) return false;
      } else if (c == '}' || c == ']') {
        --depth;
      }
      ++p_;
    } while (depth > 0 && p_ != end_);
    return depth == 0;
  }

  const char* p_;
  const char* end_;
};

}  // namespace

std::optional<std::variant<SampleInput, Problem>> parse_json_sample_body_fast(std::string_view body,
                                                                              bool batch_fields) {
  FastBody read;
  if (!FastReader(body).read(&read)) return std::nullopt;
  SampleInput input;
  if (auto p = read_fields(read.rest, batch_fields, SampleInput{}, &input)) return *p;
  if (read.samples.rows > kMaxSamplesPerBatch) return too_many_samples();
  input.samples = std::move(read.samples.values);
  if (read.accel) {
    if (read.accel->rows > kMaxSamplesPerBatch) return too_many_samples();
    input.accel = std::move(read.accel->values);
    if (auto p = not_parallel(input.accel.size(), input.samples.size())) return *p;
  }
  return finish(std::move(input));
}

std::variant<SampleInput, Problem> parse_sample_body(BodyKind kind, std::string_view body,
                                                     const Query& query, bool batch_fields) {
  if (kind == BodyKind::csv) return from_csv(body, query, batch_fields);
  if (auto fast = parse_json_sample_body_fast(body, batch_fields)) return std::move(*fast);
  // The exact path: every body the fast reader declines (all malformed ones among them).
  auto doc = parse_json_body(body);
  if (auto* p = std::get_if<Problem>(&doc)) return *p;
  return sample_input_from_json(std::get<json>(doc), batch_fields, SampleInput{});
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
  if (ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(v))
    return std::nullopt;
  return v;
}

std::optional<int64_t> parse_integer(std::string_view text) {
  if (text.empty()) return std::nullopt;
  int64_t v = 0;
  auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || ptr != text.data() + text.size()) return std::nullopt;
  return v;
}

std::variant<std::monostate, int64_t, Problem> query_time(const Query& query,
                                                          std::string_view name) {
  auto v = query_value(query, name);
  if (!v) return std::monostate{};
  auto t = wire::parse_rfc3339(*v);
  if (!t)
    return bad_parameter(std::string(name) +
                         " must be an RFC 3339 date-time such as 2026-12-14T03:00:00Z" +
                         plus_sign_hint(*v));
  return *t;
}

std::variant<CalibrationSelector, Problem> parse_calibration_selector(const Query& query) {
  CalibrationSelector selector;
  auto at = query_time(query, "at");
  if (auto* p = std::get_if<Problem>(&at)) return *p;
  if (auto* t = std::get_if<int64_t>(&at)) selector.at_us = *t;
  if (std::optional<std::string> policy = query_value(query, "policy")) {
    if (!selector.at_us) return bad_parameter("policy needs at=RFC3339");
    if (*policy == "before")
      selector.policy = storage::TimePolicy::before;
    else if (*policy == "after")
      selector.policy = storage::TimePolicy::after;
    else if (*policy == "nearest")
      selector.policy = storage::TimePolicy::nearest;
    else
      return bad_parameter("policy must be before, after or nearest");
    selector.policy_name = *policy;
  }
  auto temperature = query_temperature(query);
  if (auto* p = std::get_if<Problem>(&temperature)) return *p;
  if (auto* t = std::get_if<double>(&temperature)) selector.temperature_c = *t;
  return selector;
}

std::variant<std::monostate, double, Problem> query_number(const Query& query,
                                                           std::string_view name) {
  auto v = query_value(query, name);
  if (!v) return std::monostate{};
  auto n = parse_number(*v);
  if (!n) return bad_parameter(std::string(name) + " must be a finite decimal number");
  return *n;
}

std::variant<std::monostate, double, Problem> query_temperature(const Query& query) {
  auto t = query_number(query, "temperature_c");
  if (auto* v = std::get_if<double>(&t))
    if (auto p = check_temperature(*v)) return *p;
  return t;
}

std::variant<std::monostate, int64_t, Problem> query_integer(const Query& query,
                                                             std::string_view name, int64_t min,
                                                             int64_t max) {
  assert(min <= max && "a non-empty range");
  auto v = query_value(query, name);
  if (!v) return std::monostate{};
  auto n = parse_integer(*v);
  if (!n || *n < min || *n > max)
    return bad_parameter(std::string(name) + " must be an integer from " + std::to_string(min) +
                         " to " + std::to_string(max));
  return *n;
}

std::variant<int, Problem> page_limit(const Query& query, int default_limit) {
  assert(default_limit >= 1 && default_limit <= wire::kMaxPageSize);
  auto limit = query_integer(query, "limit", 1, wire::kMaxPageSize);
  if (auto* p = std::get_if<Problem>(&limit)) return std::move(*p);
  if (auto* n = std::get_if<int64_t>(&limit)) return static_cast<int>(*n);
  return default_limit;
}

std::optional<std::size_t> negotiate(std::string_view accept,
                                     const std::vector<std::string_view>& offered) {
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
      if (type == o)
        specificity = 2;
      else if (type == "*/*")
        specificity = 0;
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
