// Unit tests of the problem mapping: stable slugs, no internals in bodies.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "magcal/api/problem.hpp"

namespace magcal::api {
namespace {

TEST(Problem, RendersRfc9457Body) {
  auto doc = nlohmann::json::parse(
      render_problem({422, "invalid-samples", "sample 17 has a non-finite y"}, "/v1/fit", "abc"));
  EXPECT_EQ(doc["type"], "https://magcald.dev/problems/invalid-samples");
  EXPECT_EQ(doc["title"], "Invalid samples");
  EXPECT_EQ(doc["status"], 422);
  EXPECT_EQ(doc["detail"], "sample 17 has a non-finite y");
  EXPECT_EQ(doc["instance"], "/v1/fit");
  EXPECT_EQ(doc["request_id"], "abc");
}

TEST(Problem, InvalidUtf8InDetailDoesNotThrow) {
  std::string text;
  EXPECT_NO_THROW(
      text = render_problem({400, "invalid-device-id", "bad \xff\xfe id"}, "/v1/devices/\xff", ""));
  EXPECT_FALSE(nlohmann::json::parse(text, nullptr, false).is_discarded());
}

TEST(Problem, FitErrors) {
  EXPECT_EQ(problem_from_fit_error({FitErrorCode::too_few_samples, "3 < 9", {}}).slug,
            "too-few-samples");
  EXPECT_EQ(problem_from_fit_error({FitErrorCode::too_few_samples, "3 < 9", {}}).status, 422);
  EXPECT_EQ(problem_from_fit_error({FitErrorCode::non_finite, "sample 2", 2}).slug,
            "invalid-samples");
  EXPECT_EQ(problem_from_fit_error({FitErrorCode::degenerate_samples, "collinear", {}}).status,
            422);
  EXPECT_EQ(problem_from_fit_error({FitErrorCode::invalid_option, "reference_field", {}}).status,
            400);
}

TEST(Problem, StorageFailuresNeverLeakTheirMessage) {
  using storage::StatusCode;
  const std::string secret = "/var/lib/magcald/db.sqlite: disk I/O error SQLITE_IOERR_FSYNC";
  for (StatusCode code : {StatusCode::read_only, StatusCode::busy, StatusCode::io_error,
                          StatusCode::corrupt, StatusCode::too_new, StatusCode::shutting_down}) {
    Problem p = problem_from_storage({code, secret});
    EXPECT_EQ(p.status, 503) << storage::to_string(code);
    EXPECT_EQ(p.slug, "unavailable");
    EXPECT_EQ(p.detail.find("sqlite"), std::string::npos);
    EXPECT_EQ(p.detail.find("/var"), std::string::npos);
  }
  EXPECT_EQ(problem_from_storage({StatusCode::not_found, secret}, "no-calibration", "none").slug,
            "no-calibration");
  EXPECT_EQ(problem_from_storage({StatusCode::not_found, secret}, "no-calibration", "none").detail,
            "none");
  EXPECT_EQ(problem_from_storage({StatusCode::invalid, secret}).status, 400);
  EXPECT_EQ(problem_from_storage({StatusCode::conflict, secret}).status, 409);
  EXPECT_TRUE(is_database_error(StatusCode::io_error));
  EXPECT_FALSE(is_database_error(StatusCode::not_found));
}

TEST(Problem, EveryContractSlugHasATitle) {
  for (const char* slug : {"malformed-body",     "invalid-device-id",
                           "invalid-parameter",  "unknown-parameter",
                           "invalid-samples",    "too-few-samples",
                           "unknown-unit",       "unknown-model",
                           "payload-too-large",  "unsupported-media-type",
                           "length-required",    "unsupported-encoding",
                           "not-found",          "no-calibration",
                           "unknown-device",     "recorded-at-in-future",
                           "method-not-allowed", "not-acceptable",
                           "unauthorized",       "forbidden",
                           "unavailable",        "internal"}) {
    EXPECT_NE(problem_title(slug), "Error") << slug;
  }
}

TEST(Problem, BareStatuses) {
  EXPECT_EQ(problem_for_status(404).slug, "not-found");
  EXPECT_EQ(problem_for_status(413).slug, "payload-too-large");
  EXPECT_EQ(problem_for_status(400).status, 400);
  EXPECT_EQ(problem_for_status(500).slug, "internal");
  EXPECT_EQ(problem_for_status(503).slug, "unavailable");
}

}  // namespace
}  // namespace magcal::api
