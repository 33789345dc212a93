// json_reader.hpp — type-checked reading of one JSON object's members (private to the wire
// library). Every accessor checks the member's type before it reads it, so a hostile document can
// make a decoder fail but never throw; the first failure is kept as the error, naming the member.
#pragma once

#include <cassert>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "magcal/fit.hpp"
#include "magcal/wire.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::wire::detail {

class ObjectReader {
 public:
  // `doc` must outlive the reader; `error` receives the first failure (not null).
  ObjectReader(const nlohmann::json& doc, std::string* error) : doc_(doc), error_(error) {
    assert(error != nullptr && "a decoder reports its failure");
    if (!doc.is_object()) fail("expected a JSON object");
  }
  bool ok() const { return ok_; }

  // Required members: absent or null is an error.
  void number(const char* key, double* out) {
    if (const auto* v = required(key)) read_number(key, *v, out);
  }
  // A number that may be null (NaN when null: what to_json writes for a non-finite value).
  void number_or_nan(const char* key, double* out) {
    const auto* v = member(key);
    if (v == nullptr) {
      if (ok_ && !doc_.contains(key)) fail(std::string("missing '") + key + "'");
      *out = std::numeric_limits<double>::quiet_NaN();
      return;
    }
    read_number(key, *v, out);
  }
  void integer(const char* key, int64_t* out) {
    if (const auto* v = required(key)) read_integer(key, *v, out);
  }
  void boolean(const char* key, bool* out) {
    const auto* v = required(key);
    if (v == nullptr) return;
    if (!v->is_boolean()) return fail(std::string("'") + key + "' must be true or false");
    *out = v->get<bool>();
  }
  void string(const char* key, std::string* out) {
    if (const auto* v = required(key)) read_string(key, *v, out);
  }
  void time(const char* key, int64_t* out) {
    if (const auto* v = required(key)) read_time(key, *v, out);
  }
  void vec3(const char* key, Vec3* out) {
    const auto* v = required(key);
    if (v == nullptr) return;
    bool good = v->is_array() && v->size() == 3;
    for (std::size_t i = 0; good && i < 3; ++i) good = (*v)[i].is_number();
    if (!good) return fail(std::string("'") + key + "' must be an array of 3 numbers");
    for (std::size_t i = 0; i < 3; ++i) (*out)[i] = (*v)[i].get<double>();
  }
  void mat3(const char* key, Mat3* out) {
    const auto* v = required(key);
    if (v == nullptr) return;
    bool good = v->is_array() && v->size() == 3;
    for (std::size_t r = 0; good && r < 3; ++r) {
      const auto& row = (*v)[r];
      good = row.is_array() && row.size() == 3;
      for (std::size_t c = 0; good && c < 3; ++c) good = row[c].is_number();
    }
    if (!good) return fail(std::string("'") + key + "' must be a 3x3 array of numbers");
    for (std::size_t r = 0; r < 3; ++r)
      for (std::size_t c = 0; c < 3; ++c) (*out)[r][c] = (*v)[r][c].get<double>();
  }
  void unit(const char* key, Unit* out) {
    std::string text;
    string(key, &text);
    if (!ok_) return;
    if (auto u = parse_unit(text)) {
      *out = *u;
      return;
    }
    fail(std::string("'") + key + "' must be one of uT, nT, mG, G, counts");
  }

  // Optional members: absent or null leaves nullopt.
  void number(const char* key, std::optional<double>* out) {
    out->reset();
    if (const auto* v = member(key)) read_number(key, *v, &out->emplace());
  }
  void integer(const char* key, std::optional<int64_t>* out) {
    out->reset();
    if (const auto* v = member(key)) read_integer(key, *v, &out->emplace());
  }
  void string(const char* key, std::optional<std::string>* out) {
    out->reset();
    if (const auto* v = member(key)) read_string(key, *v, &out->emplace());
  }
  void time(const char* key, std::optional<int64_t>* out) {
    out->reset();
    if (const auto* v = member(key)) read_time(key, *v, &out->emplace());
  }

  // Members decoded by the type's wire::from_json (declared in responses.hpp).
  template <class T>
  void object(const char* key, T* out) {
    if (const auto* v = required(key)) nested(key, *v, out);
  }
  template <class T>
  void object(const char* key, std::optional<T>* out) {
    out->reset();
    if (const auto* v = member(key)) nested(key, *v, &out->emplace());
  }
  template <class T>
  void array(const char* key, std::vector<T>* out) {
    out->clear();
    const auto* v = required(key);
    if (v == nullptr) return;
    if (!v->is_array()) return fail(std::string("'") + key + "' must be an array");
    out->resize(v->size());
    for (std::size_t i = 0; ok_ && i < v->size(); ++i)
      nested((std::string(key) + "[" + std::to_string(i) + "]").c_str(), (*v)[i], &(*out)[i]);
  }
  void strings(const char* key, std::vector<std::string>* out) {
    out->clear();
    const auto* v = required(key);
    if (v == nullptr) return;
    bool good = v->is_array();
    for (std::size_t i = 0; good && i < v->size(); ++i) good = (*v)[i].is_string();
    if (!good) return fail(std::string("'") + key + "' must be an array of strings");
    for (const auto& s : *v) out->push_back(s.get<std::string>());
  }

  void fail(std::string message) {
    if (!ok_) return;
    ok_ = false;
    *error_ = std::move(message);
  }

 private:
  // The member, or nullptr when absent or null (and nothing to read after a failure).
  const nlohmann::json* member(const char* key) {
    if (!ok_) return nullptr;
    auto it = doc_.find(key);
    return it == doc_.end() || it->is_null() ? nullptr : &*it;
  }
  const nlohmann::json* required(const char* key) {
    const auto* v = member(key);
    if (v == nullptr) fail(std::string("missing '") + key + "'");
    return v;
  }
  void read_number(const char* key, const nlohmann::json& v, double* out) {
    if (!v.is_number()) return fail(std::string("'") + key + "' must be a number");
    *out = v.get<double>();
  }
  void read_integer(const char* key, const nlohmann::json& v, int64_t* out) {
    if (!v.is_number_integer() ||
        (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t{INT64_MAX}))
      return fail(std::string("'") + key + "' must be an integer");
    *out = v.get<int64_t>();
  }
  void read_string(const char* key, const nlohmann::json& v, std::string* out) {
    if (!v.is_string()) return fail(std::string("'") + key + "' must be a string");
    *out = v.get<std::string>();
  }
  void read_time(const char* key, const nlohmann::json& v, int64_t* out) {
    std::optional<int64_t> t =
        v.is_string() ? parse_rfc3339(v.get_ref<const std::string&>()) : std::nullopt;
    if (!t) return fail(std::string("'") + key + "' must be an RFC 3339 time");
    *out = *t;
  }
  template <class T>
  void nested(const char* key, const nlohmann::json& v, T* out) {
    std::string inner;
    if (!::magcal::wire::from_json(v, out, &inner)) fail(std::string("'") + key + "': " + inner);
  }

  const nlohmann::json& doc_;
  std::string* error_;
  bool ok_ = true;
};

}  // namespace magcal::wire::detail
