// operations.cpp — the operational routes: GET /healthz (process alive), GET /readyz (database
// answers and not shutting down), GET /metrics (Prometheus text), GET /v1/openapi.json.
#include "handlers.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::api::operations {

Reply healthz() { return json_reply(200, dump(wire::to_json(wire::StatusBody{"ok"}))); }

Reply readyz(ServiceContext& context) {
  if (!context.ready.load())
    return problem_reply({503, "unavailable", "not ready (starting or shutting down)"});
  storage::Status ping = context.db.ping();
  if (!ping.ok())
    return problem_reply(storage_failure(context, ping, "unavailable", "database not answering"));
  return json_reply(200, dump(wire::to_json(wire::StatusBody{"ready"})));
}

Reply metrics(ServiceContext& context) {
  Reply r = json_reply(200, context.metrics.render());
  r.content_type = "text/plain; version=0.0.4; charset=utf-8";
  return r;
}

Reply openapi() { return json_reply(200, std::string(openapi_document())); }

}  // namespace magcal::api::operations
