// access.cpp — route requirement + token table → allow, or the 401/403 problem (see access.hpp).
#include "magcal/api/access.hpp"

namespace magcal::api {

std::optional<AccessRefusal> check_access(const auth::TokenTable& tokens, const Route& route,
                                          const std::vector<std::string_view>& authorization) {
  const bool checked = !tokens.empty() && route.access != auth::Role::open;
  if (checked && authorization.size() > 1) {
    AccessRefusal refusal;
    refusal.problem = {
        400, "invalid-authorization",
        "send one Authorization header, not " + std::to_string(authorization.size())};
    refusal.headers.emplace_back("WWW-Authenticate",
                                 R"(Bearer realm="magcald", error="invalid_request")");
    return refusal;
  }
  const std::string_view header = authorization.empty() ? std::string_view{} : authorization[0];
  const auth::AuthResult result = auth::authorize(tokens, header, route.access);
  if (result.decision == auth::Decision::allow) return std::nullopt;
  AccessRefusal refusal;
  refusal.problem = result.decision == auth::Decision::forbidden
                        ? Problem{403, "forbidden", result.detail}
                        : Problem{401, "unauthorized", result.detail};
  refusal.headers.emplace_back("WWW-Authenticate", result.www_authenticate);
  return refusal;
}

}  // namespace magcal::api
