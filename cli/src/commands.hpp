// commands.hpp — the `magcal` subcommands. Each returns the process exit status (output.hpp) and
// prints at most one error line on stderr.
#pragma once

#include <memory>
#include <string>

#include "args.hpp"
#include "http.hpp"

namespace magcal::cli {

struct Context {
  ParsedArgs args;
  ServerConfig server;
  bool json = false;
  bool quiet = false;
  // The HTTP client, created on first use (offline commands never need one). nullptr after
  // printing the reason (invalid URL).
  HttpClient* http();

 private:
  std::unique_ptr<HttpClient> http_;
};

int cmd_fit(Context& ctx);
int cmd_upload(Context& ctx);
int cmd_get(Context& ctx);
int cmd_history(Context& ctx);
int cmd_devices(Context& ctx);
int cmd_drift(Context& ctx);
int cmd_thermal(Context& ctx);
int cmd_apply(Context& ctx);
int cmd_suit_get(Context& ctx);
int cmd_suit_put(Context& ctx);
int cmd_suit_delete(Context& ctx);
int cmd_suit_upload(Context& ctx);
int cmd_export(Context& ctx);
int cmd_suit_export(Context& ctx);

}  // namespace magcal::cli
