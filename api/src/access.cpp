// access.cpp — route requirement + token table → allow, or the 401/403 problem (see access.hpp).
#include "magcal/api/access.hpp"

namespace magcal::api {

std::optional<AccessRefusal> check_access(const auth::TokenTable& tokens, const Route& route,
                                          std::string_view authorization) {
  const auth::AuthResult result = auth::authorize(tokens, authorization, route.access);
  if (result.decision == auth::Decision::allow) return std::nullopt;
  AccessRefusal refusal;
  refusal.problem = result.decision == auth::Decision::forbidden
                        ? Problem{403, "forbidden", result.detail}
                        : Problem{401, "unauthorized", result.detail};
  refusal.headers.emplace_back("WWW-Authenticate", result.www_authenticate);
  return refusal;
}

}  // namespace magcal::api
