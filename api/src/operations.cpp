// operations.cpp — the operational routes: GET /healthz (process alive), GET /readyz (database
// answers and not shutting down), GET /metrics (Prometheus text), GET /v1/openapi.json.
//
// Readiness and writes: a database that refuses writes (disk full, read-only, a standby) still
// serves every read, so /readyz stays 200 and says `"writable": false` — a 503 would take the
// reads out of a load balancer's rotation too. Uploads meanwhile get 503 with Retry-After, and a
// balancer that routes uploads apart from reads checks the field (docs/api-contract.md).
#include "handlers.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::api::operations {

Reply healthz() {
  return json_reply(200, dump(wire::to_json(wire::StatusBody{"ok", std::nullopt})));
}

Reply readyz(ServiceContext& context) {
  if (!context.ready.load())
    return problem_reply({503, "unavailable", "not ready (starting or shutting down)"});
  storage::Status ping = context.db.ping();
  if (!ping.ok())
    return problem_reply(storage_failure(context, ping, "unavailable", "database not answering"));
  const storage::Status writable = context.db.check_writable();
  if (!writable.ok() && writable.code != storage::StatusCode::read_only)
    return problem_reply(
        storage_failure(context, writable, "unavailable", "database not answering"));
  return json_reply(200, dump(wire::to_json(wire::StatusBody{"ready", writable.ok()})));
}

Reply metrics(ServiceContext& context) {
  Reply r = json_reply(200, context.metrics.render());
  r.content_type = "text/plain; version=0.0.4; charset=utf-8";
  return r;
}

Reply openapi() { return json_reply(200, std::string(openapi_document())); }

}  // namespace magcal::api::operations
