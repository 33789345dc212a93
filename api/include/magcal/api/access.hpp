// magcal/api/access.hpp — the access check of one request: the route table's requirement, the
// token table, and the 401/403 problem that refuses it.
//
// The route decides what is required (Route::access, routes.hpp), magcal_auth decides whether the
// presented Authorization header meets it (auth::authorize), and this adapter turns a refusal
// into the problem+json and WWW-Authenticate header the client gets (RFC 6750 §3). The dispatcher
// calls it in its pre-routing step, before any body byte is read, for every request that matched
// a route; dashboard files and unknown paths never reach it.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "magcal/api/problem.hpp"
#include "magcal/api/routes.hpp"
#include "magcal/auth.hpp"

namespace magcal::api {

struct AccessRefusal {
  Problem problem;  // 400 invalid-authorization / 401 unauthorized / 403 forbidden
  std::vector<std::pair<std::string, std::string>> headers;  // WWW-Authenticate
};

// The access decision for one request to `route`.
//   takes    the configured tokens (empty: open mode, everything allowed), the matched route
//            and every Authorization header value of the request, each whole (bytes after a NUL
//            included; none when absent);
//   returns  nullopt to go on, or the refusal to send (400 when the request carries more than
//            one Authorization header — which one counts would be a guess, and proxies may pick
//            another; 401 without a usable token, 403 when the token's role is below the
//            route's requirement);
//   never    throws, logs or echoes the header.
std::optional<AccessRefusal> check_access(const auth::TokenTable& tokens, const Route& route,
                                          const std::vector<std::string_view>& authorization);

}  // namespace magcal::api
