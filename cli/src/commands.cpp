// commands.cpp — the subcommands of `magcal` (see docs/cli.md and `magcal COMMAND --help`).
//
// Offline commands (fit, apply --calibration) use fit/ and the wire codec directly; the others
// talk to magcald over HTTP (http.hpp) and render its JSON either as tables (default) or as the
// server's own JSON (--json) so scripts see exactly the wire contract (docs/api-contract.md).
#include "commands.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>

#include "apply_stream.hpp"
#include "magcal/fit.hpp"
#include "magcal/wire.hpp"
#include "output.hpp"

namespace magcal::cli {
namespace {

using nlohmann::json;

// Uploads larger than this show progress on stderr; smaller ones finish before a human could
// read a progress line.
constexpr std::size_t kProgressThresholdBytes = 1 << 20;
// Largest CSV the CLI reads into memory for fit/upload (the server's default body limit is
// 8 MiB; offline fits may be larger, but not unbounded).
constexpr std::size_t kMaxInputBytes = std::size_t{1} << 30;
// Pages fetched by `history` (server page size ≤ 100 by contract default 50).
constexpr long long kDefaultHistoryLimit = 50;

struct Failure {
  int status;
  std::string reason;
};

int fail(int status, const std::string& reason) {
  print_error(reason);
  return status;
}

// Reads a whole file ("-" = stdin). nullopt + reason on failure.
std::optional<std::string> read_file(const std::string& path, std::string* reason) {
  const int fd = path == "-" ? 0 : ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    *reason = "cannot open '" + path + "': " + std::strerror(errno);
    return std::nullopt;
  }
  std::string data;
  char buf[1 << 16];
  while (true) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      *reason = "cannot read '" + path + "': " + std::strerror(errno);
      if (fd != 0) ::close(fd);
      return std::nullopt;
    }
    if (n == 0) break;
    data.append(buf, static_cast<std::size_t>(n));
    if (data.size() > kMaxInputBytes) {
      *reason = "'" + path + "' is larger than 1 GiB";
      if (fd != 0) ::close(fd);
      return std::nullopt;
    }
  }
  if (fd != 0) ::close(fd);
  return data;
}

bool write_text_file(const std::string& path, const std::string& content, std::string* reason) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << content;
  out.close();
  if (!out) {
    *reason = "cannot write '" + path + "'";
    return false;
  }
  return true;
}

// Parses the CSV of `path` with the shared wire codec (the server parses the same way).
std::optional<std::vector<Vec3>> load_samples(const std::string& path, const std::string& text,
                                              std::string* reason) {
  auto parsed = wire::samples_from_csv(text);
  if (auto* e = std::get_if<wire::ParseError>(&parsed)) {
    *reason = path + ": " + e->detail;
    return std::nullopt;
  }
  return std::get<std::vector<Vec3>>(std::move(parsed));
}

std::optional<std::string> checked_id(const std::string& id, const char* what,
                                      std::string* reason) {
  if (!wire::valid_id(id)) {
    *reason =
        std::string("invalid ") + what + " '" + id + "' (1-64 characters of A-Z a-z 0-9 . _ : -)";
    return std::nullopt;
  }
  return id;
}

// Builds "?a=1&b=2" from the options present.
class Query {
 public:
  void add(const std::string& key, const std::optional<std::string>& value) {
    if (!value) return;
    text_ += (text_.empty() ? "?" : "&") + key + "=" + url_encode(*value);
  }
  const std::string& str() const { return text_; }

 private:
  std::string text_;
};

// Validates the options shared by fit/upload/suit upload; fills `query` when given.
std::optional<Failure> check_fit_options(const ParsedArgs& a, Query* query) {
  if (auto u = a.value("unit"); u && !parse_unit(*u))
    return Failure{kExitUsage, "unknown unit '" + *u + "' (one of uT, nT, mG, G, counts)"};
  if (auto m = a.value("model"); m && !parse_model(*m))
    return Failure{kExitUsage, "unknown model '" + *m + "' (one of auto, offset, diagonal, full)"};
  if (auto r = a.value("reference-field"); r && !(parse_double(*r) && *parse_double(*r) > 0))
    return Failure{kExitUsage, "--reference-field must be a positive number, not '" + *r + "'"};
  if (auto t = a.value("recorded-at"); t && !wire::parse_rfc3339(*t))
    return Failure{kExitUsage,
                   "--recorded-at must be an RFC 3339 time such as "
                   "2026-12-14T03:00:00Z, not '" +
                       *t + "'"};
  if (auto c = a.value("temperature"); c && !parse_double(*c))
    return Failure{kExitUsage,
                   "--temperature must be a number of degrees Celsius, not '" + *c + "'"};
  if (query) {
    query->add("unit", a.value("unit"));
    query->add("model", a.value("model"));
    query->add("reference_field", a.value("reference-field"));
    query->add("recorded_at", a.value("recorded-at"));
    query->add("temperature_c", a.value("temperature"));
  }
  return std::nullopt;
}

// Sends a request's result through the common checks: transport, 2xx, JSON body.
std::optional<json> expect_json(const HttpResult& r, Context& ctx, int* status) {
  if (r.status < 200 || r.status >= 300) {
    *status = fail(failure_status(r), describe_failure(r, ctx.server.url));
    return std::nullopt;
  }
  auto doc = json::parse(r.body, nullptr, false);
  if (doc.is_discarded()) {
    *status = fail(kExitFailure,
                   "the server's answer is not JSON (HTTP " + std::to_string(r.status) + ")");
    return std::nullopt;
  }
  return doc;
}

const json& at(const json& doc, const char* key) {
  static const json null;
  return doc.is_object() && doc.contains(key) ? doc[key] : null;
}

void print_json(const json& doc) { std::cout << doc.dump(2) << "\n"; }

// Progress on stderr: a rewritten line on a terminal, else a line per quarter.
class ProgressPrinter {
 public:
  explicit ProgressPrinter(bool enabled) : enabled_(enabled), tty_(::isatty(2) == 1) {}
  void operator()(std::size_t sent, std::size_t total) {
    if (!enabled_ || total == 0) return;
    const int pct =
        static_cast<int>(100.0 * static_cast<double>(sent) / static_cast<double>(total));
    if (tty_) {
      std::fprintf(stderr, "\ruploading %3d %% (%.1f of %.1f MiB)", pct, sent / 1048576.0,
                   total / 1048576.0);
      if (sent == total) std::fprintf(stderr, "\nwaiting for the fit...\n");
    } else if (pct >= next_pct_) {
      std::fprintf(stderr, "uploading %d %% (%.1f of %.1f MiB)\n", pct, sent / 1048576.0,
                   total / 1048576.0);
      next_pct_ = (pct / 25 + 1) * 25;
    }
  }

 private:
  bool enabled_;
  bool tty_;
  int next_pct_ = 25;
};

std::string coverage_text(const json& c) {
  const auto& cov = at(c, "coverage");
  if (!at(cov, "fraction").is_number()) return "-";
  return num(cov["fraction"].get<double>() * 100, 3) + " %";
}

// The plain-words outcome of an upload (one device).
std::string describe_upload(const std::string& device, const json& resp) {
  const auto& cal = at(resp, "calibration");
  std::ostringstream out;
  const bool accepted = at(cal, "accepted").is_boolean() && cal["accepted"].get<bool>();
  out << "batch " << text(at(resp, "batch_id")) << " for " << device << ": ";
  if (accepted) {
    out << "accepted";
    if (at(resp, "current").is_boolean())
      out << (resp["current"].get<bool>() ? ", now the current calibration"
                                          : ", but a newer recording stays current");
    out << "\n";
  } else {
    out << "REFUSED, the device keeps its previous calibration\n";
    const auto& notes = at(cal, "notes");
    const auto& reasons = at(cal, "reasons");
    for (std::size_t i = 0; reasons.is_array() && i < reasons.size(); ++i)
      out << "  why: " << text(reasons[i])
          << (notes.is_array() && i < notes.size() ? " - " + text(notes[i]) : "") << "\n";
  }
  const std::string unit = text(at(cal, "unit"));
  out << "coverage " << coverage_text(cal) << ", offset " << vec(at(cal, "offset")) << " " << unit
      << " \xC2\xB1 " << vec(at(at(cal, "uncertainty"), "offset_std"), 2) << " (1\xCF\x83), rmse "
      << num(at(cal, "rmse"), 3) << " " << unit << ", field " << num(at(cal, "field_strength"))
      << " " << unit << "\n";
  const auto& drift = at(resp, "drift");
  if (drift.is_object())
    out << "drift: " << text(at(drift, "verdict")) << " - " << text(at(drift, "reason")) << "\n";
  return out.str();
}

// Calibration (soft iron, offset) for apply: from a file (a calibration document or a fetch
// response holding one under "calibration") or from the server.
std::optional<Calibration> calibration_from_doc(const json& doc, std::string* reason) {
  const json& cal = doc.is_object() && doc.contains("calibration") ? doc["calibration"] : doc;
  std::string error;
  auto c = wire::calibration_from_json(cal, &error);
  if (!c) *reason = "not a calibration document: " + error;
  return c;
}

}  // namespace

HttpClient* Context::http() {
  if (http_) return http_.get();
  std::string error;
  http_ = HttpClient::create(server, &error);
  if (!http_) print_error(error);
  return http_.get();
}

// ---- fit (offline) ---------------------------------------------------------------------------
int cmd_fit(Context& ctx) {
  const auto& a = ctx.args;
  if (auto f = check_fit_options(a, nullptr)) return fail(f->status, f->reason);
  std::string reason;
  const std::string& path = a.positionals[0];
  const auto data = read_file(path, &reason);
  if (!data) return fail(kExitFailure, reason);
  const auto samples = load_samples(path, *data, &reason);
  if (!samples) return fail(kExitFailure, reason);

  FitRequest request;
  request.samples = *samples;
  request.unit = parse_unit(a.value("unit").value_or("uT")).value();
  request.model = parse_model(a.value("model").value_or("auto")).value();
  if (auto r = a.value("reference-field")) request.options.reference_field = parse_double(*r);
  const FitResult result = fit(request);
  if (const auto* e = std::get_if<FitError>(&result))
    return fail(kExitFailure, "cannot fit " + path + ": " + e->detail);
  const json doc = wire::to_json(std::get<Calibration>(result));
  if (auto out = a.value("output"); out && !write_text_file(*out, doc.dump(2) + "\n", &reason))
    return fail(kExitFailure, reason);
  if (ctx.json)
    print_json(doc);
  else
    std::cout << describe_calibration(doc);
  return doc["accepted"].get<bool>() ? kExitOk : kExitRefused;
}

// ---- upload ----------------------------------------------------------------------------------
int cmd_upload(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto device = checked_id(a.positionals[0], "device id", &reason);
  if (!device) return fail(kExitUsage, reason);
  Query query;
  if (auto f = check_fit_options(a, &query)) return fail(f->status, f->reason);
  const std::string& path = a.positionals[1];
  const auto data = read_file(path, &reason);
  if (!data) return fail(kExitFailure, reason);
  // Parse locally first: a broken file fails here with its line number, before any network.
  const auto samples = load_samples(path, *data, &reason);
  if (!samples) return fail(kExitFailure, reason);
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  const bool show = !ctx.quiet && data->size() > kProgressThresholdBytes;
  if (show)
    std::fprintf(stderr, "%s: %zu samples, %.1f MiB\n", path.c_str(), samples->size(),
                 data->size() / 1048576.0);
  ProgressPrinter progress(show);
  const HttpResult r = http->post("/v1/devices/" + *device + "/batches" + query.str(), *data,
                                  "text/csv", std::ref(progress));
  int status = kExitOk;
  const auto resp = expect_json(r, ctx, &status);
  if (!resp) return status;
  if (ctx.json)
    print_json(*resp);
  else
    std::cout << describe_upload(*device, *resp);
  const auto& accepted = at(at(*resp, "calibration"), "accepted");
  return accepted.is_boolean() && accepted.get<bool>() ? kExitOk : kExitRefused;
}

// ---- get -------------------------------------------------------------------------------------
int cmd_get(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto device = checked_id(a.positionals[0], "device id", &reason);
  if (!device) return fail(kExitUsage, reason);
  if (auto t = a.value("at"); t && !wire::parse_rfc3339(*t))
    return fail(kExitUsage, "--at must be an RFC 3339 time such as 2026-12-14T03:00:00Z");
  if (auto p = a.value("policy"); p && *p != "before" && *p != "after" && *p != "nearest")
    return fail(kExitUsage, "--policy must be before, after or nearest");
  Query query;
  query.add("at", a.value("at"));
  query.add("policy", a.value("policy"));
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  int status = kExitOk;
  const auto resp =
      expect_json(http->get("/v1/devices/" + *device + "/calibration" + query.str()), ctx, &status);
  if (!resp) return status;
  if (auto out = a.value("output");
      out && !write_text_file(*out, at(*resp, "calibration").dump(2) + "\n", &reason))
    return fail(kExitFailure, reason);
  if (ctx.json) {
    print_json(*resp);
    return kExitOk;
  }
  std::cout << *device << ": batch " << text(at(*resp, "batch_id")) << ", recorded "
            << text(at(*resp, "recorded_at"));
  if (at(*resp, "age_seconds").is_number())
    std::cout << " (" << human_duration(resp->at("age_seconds").get<double>()) << " ago)";
  if (at(*resp, "temperature_c").is_number())
    std::cout << ", at " << num(resp->at("temperature_c"), 3)
              << " \xC2\xB0"
                 "C";
  std::cout << "\n" << describe_calibration(at(*resp, "calibration"));
  return kExitOk;
}

// ---- history ---------------------------------------------------------------------------------
int cmd_history(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto device = checked_id(a.positionals[0], "device id", &reason);
  if (!device) return fail(kExitUsage, reason);
  long long limit = kDefaultHistoryLimit;
  if (auto l = a.value("limit")) {
    const auto v = parse_integer(*l);
    if (!v || *v < 1) return fail(kExitUsage, "--limit must be a positive integer");
    limit = *v;
  }
  if (a.flag("all")) limit = -1;
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  json items = json::array();
  std::optional<std::string> cursor;
  do {
    Query query;
    const long long want =
        limit < 0 ? 100 : std::min<long long>(100, limit - static_cast<long long>(items.size()));
    query.add("limit", std::to_string(want));
    query.add("cursor", cursor);
    int status = kExitOk;
    const auto page = expect_json(
        http->get("/v1/devices/" + *device + "/calibrations" + query.str()), ctx, &status);
    if (!page) return status;
    for (const auto& item : at(*page, "items")) items.push_back(item);
    cursor.reset();
    if (at(*page, "next_cursor").is_string()) cursor = (*page)["next_cursor"].get<std::string>();
  } while (cursor && (limit < 0 || static_cast<long long>(items.size()) < limit));
  if (ctx.json) {
    print_json(json{{"device_id", *device},
                    {"items", items},
                    {"next_cursor", cursor ? json(*cursor) : json(nullptr)}});
    return kExitOk;
  }
  Table t({"BATCH", "RECORDED", "ACCEPTED", "MODEL", "RMSE", "FIELD", "TEMP", "OFFSET", "REASONS"});
  for (const auto& i : items)
    t.add({text(at(i, "batch_id")), text(at(i, "recorded_at")), text(at(i, "accepted")),
           text(at(i, "model")), num(at(i, "rmse"), 3), num(at(i, "field_strength")),
           num(at(i, "temperature_c"), 3), vec(at(i, "offset")), join_strings(at(i, "reasons"))});
  std::cout << t.render();
  if (cursor) std::cout << "(more: --limit N or --all)\n";
  return kExitOk;
}

// ---- devices ---------------------------------------------------------------------------------
int cmd_devices(Context& ctx) {
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  int status = kExitOk;
  const auto resp = expect_json(http->get("/v1/devices"), ctx, &status);
  if (!resp) return status;
  if (ctx.json) {
    print_json(*resp);
    return kExitOk;
  }
  Table t({"DEVICE", "BATCHES", "ACCEPTED", "LAST UPLOAD", "CURRENT", "RMSE", "FIELD"});
  for (const auto& d : at(*resp, "devices")) {
    const auto& cur = at(d, "current");
    t.add({text(at(d, "device_id")), text(at(d, "batches")), text(at(d, "accepted_batches")),
           text(at(d, "last_upload")),
           cur.is_object() ? "batch " + text(at(cur, "batch_id")) : "none", num(at(cur, "rmse"), 3),
           num(at(cur, "field_strength"))});
  }
  std::cout << t.render();
  return kExitOk;
}

// ---- drift -----------------------------------------------------------------------------------
int cmd_drift(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto device = checked_id(a.positionals[0], "device id", &reason);
  if (!device) return fail(kExitUsage, reason);
  for (const char* t : {"since", "until"})
    if (auto v = a.value(t); v && !wire::parse_rfc3339(*v))
      return fail(kExitUsage, std::string("--") + t + " must be an RFC 3339 time");
  if (auto l = a.value("last"); l && !(parse_integer(*l) && *parse_integer(*l) >= 1))
    return fail(kExitUsage, "--last must be a positive integer");
  if (auto m = a.value("max-age"); m && !(parse_double(*m) && *parse_double(*m) > 0))
    return fail(kExitUsage, "--max-age must be a positive number of seconds");
  if (auto c = a.value("temperature"); c && !parse_double(*c))
    return fail(kExitUsage, "--temperature must be a number of degrees Celsius");
  Query query;
  query.add("since", a.value("since"));
  query.add("until", a.value("until"));
  query.add("last", a.value("last"));
  query.add("max_age", a.value("max-age"));
  query.add("temperature_c", a.value("temperature"));
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  int status = kExitOk;
  const auto resp =
      expect_json(http->get("/v1/devices/" + *device + "/drift" + query.str()), ctx, &status);
  if (!resp) return status;
  if (ctx.json) {
    print_json(*resp);
    return kExitOk;
  }
  Table t({"BATCH", "RECORDED", "OFFSET", "OFFSET 1\xCF\x83", "RADII", "FIELD", "RMSE", "TEMP"});
  for (const auto& s : at(*resp, "series"))
    t.add({text(at(s, "batch_id")), text(at(s, "recorded_at")), vec(at(s, "offset")),
           vec(at(s, "offset_std"), 2), vec(at(s, "radii")), num(at(s, "field_strength")),
           num(at(s, "rmse"), 3), num(at(s, "temperature_c"), 3)});
  std::cout << t.render();
  const auto& rep = at(*resp, "repeatability");
  if (rep.is_object())
    std::cout << "repeatability over " << text(at(*resp, "count"))
              << " calibrations (RMSE): offset " << vec(at(rep, "offset_rmse"), 3) << ", radii "
              << vec(at(rep, "radii_rmse"), 3) << ", field " << num(at(rep, "field_rmse"), 3)
              << "\n";
  const auto& change = at(*resp, "latest_change");
  if (change.is_object())
    std::cout << "latest change: offset " << vec(at(change, "offset_delta"), 3) << ", Mahalanobis "
              << num(at(change, "mahalanobis"), 3) << ", radii "
              << vec(at(change, "radii_delta"), 3) << "\n";
  const auto& baseline = at(*resp, "baseline_change");
  if (baseline.is_object())
    std::cout << "since the oldest in the window: offset " << vec(at(baseline, "offset_delta"), 3)
              << ", Mahalanobis " << num(at(baseline, "mahalanobis"), 3) << "\n";
  // The analysis' reason starts with the verdict word ("recalibrate: …"); say it once.
  const std::string verdict = text(at(*resp, "verdict"));
  std::string why = text(at(*resp, "reason"));
  if (why.rfind(verdict + ": ", 0) == 0) why.erase(0, verdict.size() + 2);
  std::cout << "verdict: " << verdict << " - " << why << "\n";
  if (at(*resp, "stale").is_boolean() && (*resp)["stale"].get<bool>())
    std::cout << "stale: " << join_strings(at(*resp, "stale_notes"), "; ") << "\n";
  return kExitOk;
}

// ---- apply -----------------------------------------------------------------------------------
int cmd_apply(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto file = a.value("calibration");
  if (file.has_value() == !a.positionals.empty())
    return fail(kExitUsage,
                "give either DEVICE or --calibration FILE.json (see magcal apply --help)");
  ApplyOptions options;
  if (auto d = a.value("digits")) {
    const auto v = parse_integer(*d);
    if (!v || *v < 1 || *v > 17) return fail(kExitUsage, "--digits must be 1 to 17");
    options.digits = static_cast<int>(*v);
  }
  std::optional<Calibration> cal;
  std::string source;
  if (file) {
    const auto text_doc = read_file(*file, &reason);
    if (!text_doc) return fail(kExitFailure, reason);
    const auto doc = json::parse(*text_doc, nullptr, false);
    if (doc.is_discarded()) return fail(kExitFailure, *file + ": not valid JSON");
    cal = calibration_from_doc(doc, &reason);
    if (!cal) return fail(kExitFailure, *file + ": " + reason);
    source = *file;
  } else {
    const auto device = checked_id(a.positionals[0], "device id", &reason);
    if (!device) return fail(kExitUsage, reason);
    if (auto t = a.value("at"); t && !wire::parse_rfc3339(*t))
      return fail(kExitUsage, "--at must be an RFC 3339 time such as 2026-12-14T03:00:00Z");
    Query query;
    query.add("at", a.value("at"));
    HttpClient* http = ctx.http();
    if (!http) return kExitUsage;
    int status = kExitOk;
    const auto resp = expect_json(
        http->get("/v1/devices/" + *device + "/calibration" + query.str()), ctx, &status);
    if (!resp) return status;
    cal = calibration_from_doc(*resp, &reason);
    if (!cal) return fail(kExitFailure, "server sent " + reason);
    source = *device + " batch " + text(at(*resp, "batch_id"));
  }
  const auto result = apply_stream(0, 1, cal->soft_iron, cal->offset, options);
  if (const auto* e = std::get_if<ApplyError>(&result))
    return fail(kExitFailure, "stdin " + e->message);
  if (!ctx.quiet)
    std::fprintf(stderr, "calibrated %llu rows with %s\n",
                 static_cast<unsigned long long>(std::get<ApplyStats>(result).rows),
                 source.c_str());
  return kExitOk;
}

// ---- suits -----------------------------------------------------------------------------------
int cmd_suit_get(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto suit = checked_id(a.positionals[0], "suit id", &reason);
  if (!suit) return fail(kExitUsage, reason);
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  int status = kExitOk;
  if (a.flag("members")) {
    const auto resp = expect_json(http->get("/v1/suits/" + *suit), ctx, &status);
    if (!resp) return status;
    if (ctx.json) {
      print_json(*resp);
      return kExitOk;
    }
    Table t({"DEVICE", "NAME"});
    for (const auto& m : at(*resp, "devices"))
      t.add(m.is_string()
                ? std::vector<std::string>{text(m), ""}
                : std::vector<std::string>{text(at(m, "device_id")), text(at(m, "name"))});
    std::cout << t.render();
    return kExitOk;
  }
  const auto resp = expect_json(http->get("/v1/suits/" + *suit + "/calibration"), ctx, &status);
  if (!resp) return status;
  if (auto out = a.value("output"); out && !write_text_file(*out, resp->dump(2) + "\n", &reason))
    return fail(kExitFailure, reason);
  if (ctx.json) {
    print_json(*resp);
    return kExitOk;
  }
  const bool ready = at(*resp, "ready").is_boolean() && (*resp)["ready"].get<bool>();
  std::size_t n = 0, n_ready = 0;
  Table t({"DEVICE", "NAME", "READY", "BATCH", "RECORDED", "RMSE", "REASON"});
  for (const auto& d : at(*resp, "devices")) {
    ++n;
    const bool r = at(d, "ready").is_boolean() && d["ready"].get<bool>();
    n_ready += r;
    t.add({text(at(d, "device_id")), text(at(d, "name")), r ? "yes" : "NO", text(at(d, "batch_id")),
           text(at(d, "recorded_at")), num(at(at(d, "calibration"), "rmse"), 3),
           text(at(d, "reason"))});
  }
  std::cout << "suit " << *suit << ": " << (ready ? "READY" : "NOT READY") << " (" << n_ready
            << " of " << n << " devices calibrated)\n"
            << t.render();
  return kExitOk;
}

int cmd_suit_put(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto suit = checked_id(a.positionals[0], "suit id", &reason);
  if (!suit) return fail(kExitUsage, reason);
  json devices = json::array();
  for (std::size_t i = 1; i < a.positionals.size(); ++i) {
    const std::string& word = a.positionals[i];
    const auto eq = word.find('=');
    const auto id = checked_id(word.substr(0, eq), "device id", &reason);
    if (!id) return fail(kExitUsage, reason);
    json member{{"device_id", *id}};
    if (eq != std::string::npos) member["name"] = word.substr(eq + 1);
    devices.push_back(member);
  }
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  int status = kExitOk;
  const auto resp = expect_json(
      http->put("/v1/suits/" + *suit, json{{"devices", devices}}.dump(), "application/json"), ctx,
      &status);
  if (!resp) return status;
  if (ctx.json)
    print_json(*resp);
  else
    std::cout << "suit " << *suit << ": " << devices.size() << " devices\n";
  return kExitOk;
}

int cmd_suit_delete(Context& ctx) {
  std::string reason;
  const auto suit = checked_id(ctx.args.positionals[0], "suit id", &reason);
  if (!suit) return fail(kExitUsage, reason);
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  const HttpResult r = http->del("/v1/suits/" + *suit);
  if (r.status < 200 || r.status >= 300)
    return fail(failure_status(r), describe_failure(r, ctx.server.url));
  if (ctx.json)
    std::cout << (r.body.empty() ? std::string("{}") : r.body) << "\n";
  else
    std::cout << "suit " << *suit << " deleted\n";
  return kExitOk;
}

int cmd_suit_upload(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto suit = checked_id(a.positionals[0], "suit id", &reason);
  if (!suit) return fail(kExitUsage, reason);
  if (auto f = check_fit_options(a, nullptr)) return fail(f->status, f->reason);
  json body = json::object();
  if (auto t = a.value("recorded-at")) body["recorded_at"] = *t;
  if (auto c = a.value("temperature")) body["temperature_c"] = *parse_double(*c);
  if (auto u = a.value("unit")) body["unit"] = *u;
  if (auto m = a.value("model")) body["model"] = *m;
  json batches = json::object();
  for (std::size_t i = 1; i < a.positionals.size(); ++i) {
    const std::string& word = a.positionals[i];
    const auto eq = word.find('=');
    if (eq == std::string::npos) return fail(kExitUsage, "'" + word + "' is not DEVICE=FILE.csv");
    const auto id = checked_id(word.substr(0, eq), "device id", &reason);
    if (!id) return fail(kExitUsage, reason);
    if (batches.contains(*id)) return fail(kExitUsage, "device '" + *id + "' given twice");
    const std::string path = word.substr(eq + 1);
    const auto data = read_file(path, &reason);
    if (!data) return fail(kExitFailure, reason);
    const auto samples = load_samples(path, *data, &reason);
    if (!samples) return fail(kExitFailure, reason);
    json rows = json::array();
    for (const auto& s : *samples) rows.push_back({s[0], s[1], s[2]});
    batches[*id] = json{{"samples", std::move(rows)}};
  }
  body["batches"] = std::move(batches);
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  const std::string payload = body.dump();
  const bool show = !ctx.quiet && payload.size() > kProgressThresholdBytes;
  ProgressPrinter progress(show);
  int status = kExitOk;
  const auto resp = expect_json(http->post("/v1/suits/" + *suit + "/batches", payload,
                                           "application/json", std::ref(progress)),
                                ctx, &status);
  if (!resp) return status;
  bool all_accepted = true;
  Table t({"DEVICE", "BATCH", "VERDICT", "COVERAGE", "RMSE", "OFFSET 1\xCF\x83"});
  for (const auto& d : at(*resp, "devices")) {
    const auto& cal = at(d, "calibration");
    const bool ok = at(d, "accepted").is_boolean() && d["accepted"].get<bool>();
    all_accepted = all_accepted && ok;
    t.add({text(at(d, "device_id")), text(at(d, "batch_id")),
           ok ? "accepted" : "refused: " + join_strings(at(d, "reasons")), coverage_text(cal),
           num(at(cal, "rmse"), 3), vec(at(at(cal, "uncertainty"), "offset_std"), 2)});
  }
  if (ctx.json) {
    print_json(*resp);
  } else {
    const bool ready = at(*resp, "ready").is_boolean() && (*resp)["ready"].get<bool>();
    std::cout << "suit " << *suit << ": " << (ready ? "READY" : "NOT READY") << "\n" << t.render();
  }
  return all_accepted ? kExitOk : kExitRefused;
}

}  // namespace magcal::cli
