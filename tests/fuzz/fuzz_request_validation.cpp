// Fuzz target: the small validators every request goes through before any work is done —
// device/suit ids, RFC 3339 times (recorded_at, ?at=, since/until), unit/model names, the
// Authorization header and the token configuration syntax (magcal_auth), and the access check of
// the route table. Properties, each checked against an independent restatement of the rule:
//   * valid_id(s) ⇔ 1–64 characters of [A-Za-z0-9._:-];
//   * a parsed RFC 3339 time formats back to text that parses to the same µs value;
//   * parse_x(to_string(v)) == v for units and models that parse;
//   * authorize() against a fixed table allows only the exact configured token (or its role's
//     superiors), and its detail is one of its fixed sentences (never echoes the input);
//   * parsing token configuration never crashes, and its error messages never contain the input's
//     secrets (checked by planting a known secret);
//   * for any "METHOD PATH" the table matches, the access check refuses an anonymous request iff
//     the route is not open (401) and a write token iff the route needs admin (403).
#include <string>
#include <string_view>

#include "fuzz_entry.hpp"
#include "magcal/api/access.hpp"
#include "magcal/api/routes.hpp"
#include "magcal/auth.hpp"
#include "magcal/wire.hpp"

namespace {

constexpr std::size_t kMaxInput = 64u << 10;  // larger than any header cpp-httplib accepts

bool id_char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' ||
         c == '_' || c == ':' || c == '-';
}

bool reference_valid_id(std::string_view s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s)
    if (!id_char(c)) return false;
  return true;
}

const std::string kKnownToken = "fuzz-known-token-0123456789";

const magcal::auth::TokenTable& fixed_table() {
  static const magcal::auth::TokenTable table = std::get<magcal::auth::TokenTable>(
      magcal::auth::TokenTable::parse_env("write:" + kKnownToken));
  return table;
}

void check_times(std::string_view text) {
  const auto micros = magcal::wire::parse_rfc3339(text);
  if (!micros) return;
  const std::string formatted = magcal::wire::format_rfc3339(*micros);
  const auto again = magcal::wire::parse_rfc3339(formatted);
  FUZZ_CHECK(again.has_value());
  FUZZ_CHECK(*again == *micros);
}

void check_names(std::string_view text) {
  if (auto unit = magcal::parse_unit(text))
    FUZZ_CHECK(magcal::parse_unit(magcal::to_string(*unit)) == unit);
  if (auto model = magcal::parse_model(text))
    FUZZ_CHECK(magcal::parse_model(magcal::to_string(*model)) == model);
  if (auto reason = magcal::parse_reason(text))
    FUZZ_CHECK(magcal::parse_reason(magcal::to_string(*reason)) == reason);
}

void check_authorization(std::string_view header) {
  using namespace magcal::auth;
  const AuthResult result = authorize(fixed_table(), header, Role::read);
  if (result.decision == Decision::allow) {
    // Only "<bearer, any case> <spaces> kKnownToken <blanks>" may pass.
    FUZZ_CHECK(header.find(kKnownToken) != std::string_view::npos);
  }
  FUZZ_CHECK(result.decision != Decision::forbidden);  // the only token has role write ≥ read
  // The detail must be one of the fixed sentences, i.e. independent of what the client sent.
  static const std::string kFixedDetails[] = {
      authorize(fixed_table(), "", Role::read).detail,
      authorize(fixed_table(), "Basic x", Role::read).detail,
      authorize(fixed_table(), "Bearer", Role::read).detail,
      authorize(fixed_table(), "Bearer not-the-known-token-00000", Role::read).detail,
      std::string()};
  bool fixed = false;
  for (const std::string& d : kFixedDetails) fixed = fixed || result.detail == d;
  FUZZ_CHECK(fixed);
  const AuthResult admin = authorize(fixed_table(), header, Role::admin);
  FUZZ_CHECK(admin.decision != Decision::allow);
}

void check_token_config(std::string_view text) {
  using namespace magcal::auth;
  // Plant a secret on a line of its own next to the fuzzed text: no message may contain it.
  const std::string secret = "PlantedSecretValue0123456789";
  const std::string file = std::string(text) + "\nread:" + secret + "\n";
  auto parsed = TokenTable::parse_file_text(file, "fuzz");
  if (std::holds_alternative<std::string>(parsed)) {
    FUZZ_CHECK(std::get<std::string>(parsed).find(secret) == std::string::npos);
  }
  (void)TokenTable::parse_env(text);
}

// "METHOD PATH": whatever route the table matches, the access check of the dispatcher enforces
// that route's declared requirement — nothing else (no path rule of its own) decides.
void check_route_access(std::string_view text) {
  using magcal::auth::Role;
  const auto space = text.find(' ');
  if (space == std::string_view::npos) return;
  const std::string_view path = text.substr(space + 1);
  const magcal::api::RouteMatch match = magcal::api::match_route(text.substr(0, space), path);
  if (match.route == nullptr) return;
  FUZZ_CHECK(magcal::api::is_api_path(path));
  const magcal::api::Route& route = *match.route;
  const auto anonymous = magcal::api::check_access(fixed_table(), route, {});
  FUZZ_CHECK(anonymous.has_value() == (route.access != Role::open));
  if (anonymous) FUZZ_CHECK(anonymous->problem.status == 401);
  const std::string write_header = "Bearer " + kKnownToken;
  const auto with_write =
      magcal::api::check_access(fixed_table(), route, {std::string_view(write_header)});
  FUZZ_CHECK(with_write.has_value() == (route.access == Role::admin));
  if (with_write) FUZZ_CHECK(with_write->problem.status == 403);
}

}  // namespace

extern "C" int MAGCAL_FUZZ_ENTRY(const uint8_t* data, std::size_t size) {
  if (size > kMaxInput) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  FUZZ_CHECK(magcal::wire::valid_id(text) == reference_valid_id(text));
  check_times(text);
  check_names(text);
  check_authorization(text);
  check_token_config(text);
  check_route_access(text);
  return 0;
}
