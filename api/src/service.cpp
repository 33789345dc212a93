// service.cpp — Service: the route id → handler switch (the handlers are in operations.cpp,
// devices.cpp, suits.cpp and drift.cpp).
#include "magcal/api/service.hpp"

#include "handlers.hpp"

namespace magcal::api {

Service::Service(storage::Database& db, Metrics& metrics, ServiceOptions options)
    : context_(db, metrics, std::move(options)) {
  context_.db.set_change_listener([this](const storage::Change& change) {
    if (change.kind == storage::Change::Kind::device) context_.cache.invalidate(change.id);
    if (change.kind == storage::Change::Kind::everything) context_.cache.set_enabled(change.live);
  });
}

Service::~Service() { context_.db.set_change_listener(nullptr); }

Reply Service::handle(const Route& route, const ApiRequest& request) {
  ServiceContext& c = context_;
  switch (route.id) {
    case RouteId::healthz: return operations::healthz();
    case RouteId::readyz: return operations::readyz(c);
    case RouteId::metrics: return operations::metrics(c);
    case RouteId::openapi: return operations::openapi();
    case RouteId::fit: return devices::fit(c, request);
    case RouteId::devices: return devices::list(c, request);
    case RouteId::device_batches_post: return devices::upload(c, request);
    case RouteId::device_calibration: return devices::calibration(c, request);
    case RouteId::device_calibrations: return devices::history(c, request);
    case RouteId::batch_samples: return devices::samples(c, request);
    case RouteId::device_drift: return drift::report(c, request);
    case RouteId::device_thermal: return drift::thermal(c, request);
    case RouteId::suits: return suits::list(c);
    case RouteId::suit_put: return suits::put(c, request);
    case RouteId::suit_get: return suits::get(c, request);
    case RouteId::suit_delete: return suits::remove(c, request);
    case RouteId::suit_calibration: return suits::calibration(c, request);
    case RouteId::suit_batches_post: return suits::upload(c, request);
    case RouteId::device_calibration_export: return exports::device(c, request);
    case RouteId::suit_calibration_export: return exports::suit(c, request);
  }
  return problem_reply({404, "not-found", "no such resource"});
}

}  // namespace magcal::api
