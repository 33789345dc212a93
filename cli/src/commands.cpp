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
#include <variant>

#include "apply_stream.hpp"
#include "magcal/auth.hpp"
#include "magcal/fit.hpp"
#include "magcal/wire.hpp"
#include "magcal/wire/responses.hpp"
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
// Entries `history` shows without --limit or --all (the server's own default page size).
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

// Parses the CSV of `path` with the shared wire codec (the server parses the same way): x,y,z
// rows, or mx,my,mz,ax,ay,az rows after that header (the accelerometer's samples too).
std::optional<wire::Recording> load_recording(const std::string& path, const std::string& text,
                                              std::string* reason) {
  auto parsed = wire::recording_from_csv(text);
  if (auto* e = std::get_if<wire::ParseError>(&parsed)) {
    *reason = path + ": " + e->detail;
    return std::nullopt;
  }
  return std::get<wire::Recording>(std::move(parsed));
}

// --accel-convention says how to read accelerometer columns; for a file without them it is a
// mistake (the option would be silently meaningless), a usage error.
std::optional<std::string> accel_convention_unused(const ParsedArgs& a, const std::string& path,
                                                   const wire::Recording& recording) {
  if (!a.value("accel-convention") || !recording.accel.empty()) return std::nullopt;
  return "--accel-convention needs accelerometer columns, but " + path +
         " has none (a 6-column file starts with the header mx,my,mz,ax,ay,az)";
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

// The first positional (DEVICE or SUIT), checked; nullopt after printing the usage error.
std::optional<std::string> id_argument(const ParsedArgs& args, const char* what) {
  std::string reason;
  auto id = checked_id(args.positionals[0], what, &reason);
  if (!id) print_error(reason);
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

// --temperature C, wherever a command takes it (a batch's temperature, or the temperature a
// calibration is compensated to or judged at): a number of degrees Celsius; its range is the
// server's to check.
std::optional<Failure> check_temperature(const ParsedArgs& a) {
  if (auto c = a.value("temperature"); c && !parse_double(*c))
    return Failure{kExitUsage,
                   "--temperature must be a number of degrees Celsius, not '" + *c + "'"};
  return std::nullopt;
}

// --frame mag|imu, wherever a command takes it (apply, export, suit export): the frame the field
// is given in.
std::optional<Failure> check_frame(const ParsedArgs& a) {
  if (auto f = a.value("frame"); f && *f != "mag" && *f != "imu")
    return Failure{kExitUsage,
                   "--frame must be mag (the magnetometer's axes, the default) or imu (the "
                   "accelerometer's, via the stored alignment), not '" +
                       *f + "'"};
  return std::nullopt;
}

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
  if (auto f = check_temperature(a)) return f;
  if (auto c = a.value("accel-convention"); c && !parse_accel_convention(*c))
    return Failure{kExitUsage, "unknown accel convention '" + *c +
                                   "' (specific_force: +1 g on the axis pointing up, or gravity)"};
  if (query) {
    query->add("unit", a.value("unit"));
    query->add("model", a.value("model"));
    query->add("reference_field", a.value("reference-field"));
    query->add("recorded_at", a.value("recorded-at"));
    query->add("temperature_c", a.value("temperature"));
    query->add("accel_convention", a.value("accel-convention"));
  }
  return std::nullopt;
}

// A 2xx answer decoded as T, the wire type of the route's body (magcal/wire/responses.hpp): the
// typed body for the human output, and the JSON as received for --json (scripts see exactly the
// wire contract).
template <class T>
struct Answer {
  json doc;
  T body;
};

// Sends a request's result through the common checks: transport, 2xx, a body that decodes as T.
// nullopt after printing why, with *status set to the exit status.
template <class T>
std::optional<Answer<T>> expect(const HttpResult& r, Context& ctx, int* status) {
  if (r.status < 200 || r.status >= 300) {
    *status = fail(failure_status(r), describe_failure(r, ctx.server.url));
    return std::nullopt;
  }
  Answer<T> answer;
  answer.doc = json::parse(r.body, nullptr, false);
  std::string error = "not JSON";
  if (answer.doc.is_discarded() || !wire::from_json(answer.doc, &answer.body, &error)) {
    *status = fail(kExitFailure, "the server's answer (HTTP " + std::to_string(r.status) +
                                     ") is not what this client expects: " + error);
    return std::nullopt;
  }
  return answer;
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

std::string coverage_text(const Calibration& c) { return num(c.coverage.fraction * 100, 3) + " %"; }

// The plain-words outcome of an upload (one device).
std::string describe_upload(const wire::UploadResult& result) {
  const Calibration& cal = result.calibration;
  std::ostringstream out;
  out << "batch " << result.batch_id << " for " << result.device_id << ": ";
  if (cal.accepted) {
    out << "accepted"
        << (result.current ? ", now the current calibration"
                           : ", but a newer recording stays current")
        << "\n";
  } else {
    out << "REFUSED, the device keeps its previous calibration\n";
    for (std::size_t i = 0; i < cal.reasons.size(); ++i)
      out << "  why: " << to_string(cal.reasons[i])
          << (i < cal.notes.size() ? " - " + cal.notes[i] : "") << "\n";
  }
  const std::string unit = unit_text(cal.unit);
  out << "coverage " << coverage_text(cal) << ", offset " << vec(cal.offset) << " " << unit
      << " \xC2\xB1 " << vec(cal.uncertainty.offset_std, 2) << " (1\xCF\x83), rmse "
      << num(cal.rmse, 3) << " " << unit << ", field " << num(cal.field_strength) << " " << unit
      << "\n";
  if (result.drift)
    out << "drift: " << to_string(result.drift->verdict) << " - " << result.drift->reason << "\n";
  if (result.alignment) out << describe_alignment(*result.alignment, cal.accepted);
  return out.str();
}

// A calibration to apply and its alignment with the accelerometer, when the batch had one.
struct AppliedCalibration {
  Calibration calibration;
  std::optional<Alignment> alignment;
};

// The calibration for apply from a file: a calibration document, or a saved fetch response
// holding one under "calibration"; with its `alignment` block when it has one.
std::optional<AppliedCalibration> calibration_from_doc(const json& doc, std::string* reason) {
  const json& cal = doc.is_object() && doc.contains("calibration") ? doc["calibration"] : doc;
  std::string error;
  auto c = wire::calibration_from_json(cal, &error);
  if (!c) {
    *reason = "not a calibration document: " + error;
    return std::nullopt;
  }
  AppliedCalibration applied{std::move(*c), std::nullopt};
  if (!wire::alignment_of_document(cal, &applied.alignment, &error)) {
    *reason = "not a calibration document: " + error;
    return std::nullopt;
  }
  return applied;
}

// The output frame of apply: the magnetometer's own axes, or the accelerometer's (IMU) axes
// through the calibration's alignment.
enum class Frame { mag, imu };

// matrix · soft_iron: the one matrix that takes raw − offset to the accelerometer's frame.
Mat3 imu_matrix(const Mat3& alignment, const Mat3& soft_iron) {
  Mat3 out{};
  for (std::size_t r = 0; r < 3; ++r)
    for (std::size_t c = 0; c < 3; ++c)
      for (std::size_t k = 0; k < 3; ++k) out[r][c] += alignment[r][k] * soft_iron[k][c];
  return out;
}

std::string bool_text(bool value) { return value ? "yes" : "no"; }

// "21.5 °C", "-" without a temperature.
std::string temperature_text(const std::optional<double>& celsius) {
  return celsius ? num(*celsius, 3) +
                       " \xC2\xB0"
                       "C"
                 : "-";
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
  const auto recording = load_recording(path, *data, &reason);
  if (!recording) return fail(kExitFailure, reason);
  if (auto unused = accel_convention_unused(a, path, *recording)) return fail(kExitUsage, *unused);

  FitRequest request;
  request.samples = recording->magnetometer;
  request.unit = parse_unit(a.value("unit").value_or("uT")).value();
  request.model = parse_model(a.value("model").value_or("auto")).value();
  if (auto r = a.value("reference-field")) request.options.reference_field = parse_double(*r);
  std::optional<Calibration> calibration;
  std::optional<Alignment> alignment;
  if (recording->accel.empty()) {
    FitResult result = fit(request);
    if (const auto* e = std::get_if<FitError>(&result))
      return fail(kExitFailure, "cannot fit " + path + ": " + e->detail);
    calibration = std::get<Calibration>(std::move(result));
  } else {
    // The server's fit of a batch with accelerometer samples (fit/, magcal/alignment.hpp).
    AlignmentOptions options;
    options.accel_convention =
        parse_accel_convention(a.value("accel-convention").value_or("specific_force")).value();
    AlignedFitResult result = fit_aligned(request, recording->accel, options);
    if (const auto* e = std::get_if<FitError>(&result))
      return fail(kExitFailure, "cannot fit " + path + ": " + e->detail);
    auto& aligned = std::get<AlignedCalibration>(result);
    calibration = std::move(aligned.calibration);
    alignment = std::move(aligned.alignment);
  }
  const json doc = wire::to_json(*calibration, alignment);
  if (auto out = a.value("output"); out && !write_text_file(*out, doc.dump(2) + "\n", &reason))
    return fail(kExitFailure, reason);
  if (ctx.json) {
    print_json(doc);
  } else {
    std::cout << describe_calibration(*calibration);
    if (alignment) std::cout << describe_alignment(*alignment, calibration->accepted);
  }
  return calibration->accepted ? kExitOk : kExitRefused;
}

namespace {

// The Idempotency-Key of an upload: --idempotency-key, none with --no-idempotency-key, else
// "magcal-" + the first 128 bits of SHA-256 over the request (path with query, then body): the
// same device, options and file give the same key, so running the command again is a retry.
std::variant<std::optional<std::string>, Failure> idempotency_key(const ParsedArgs& a,
                                                                  const std::string& target,
                                                                  std::string_view body) {
  const auto given = a.value("idempotency-key");
  if (given && a.flag("no-idempotency-key"))
    return Failure{kExitUsage, "--idempotency-key and --no-idempotency-key exclude each other"};
  if (given) return std::optional<std::string>(*given);
  if (a.flag("no-idempotency-key")) return std::optional<std::string>();
  constexpr std::size_t kKeyHexDigits = 32;  // 128 bits: no clash among a device's uploads
  std::string request = target;
  request += '\n';
  request += body;
  return std::optional<std::string>("magcal-" +
                                    auth::to_hex(auth::sha256(request)).substr(0, kKeyHexDigits));
}

}  // namespace

// ---- upload ----------------------------------------------------------------------------------
int cmd_upload(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto device = id_argument(a, "device id");
  if (!device) return kExitUsage;
  Query query;
  if (auto f = check_fit_options(a, &query)) return fail(f->status, f->reason);
  const std::string& path = a.positionals[1];
  const auto data = read_file(path, &reason);
  if (!data) return fail(kExitFailure, reason);
  // Parse locally first: a broken file fails here with its line number, before any network.
  const auto recording = load_recording(path, *data, &reason);
  if (!recording) return fail(kExitFailure, reason);
  if (auto unused = accel_convention_unused(a, path, *recording)) return fail(kExitUsage, *unused);
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  const bool show = !ctx.quiet && data->size() > kProgressThresholdBytes;
  if (show)
    std::fprintf(stderr, "%s: %zu samples%s, %.1f MiB\n", path.c_str(),
                 recording->magnetometer.size(),
                 recording->accel.empty() ? "" : " with accelerometer", data->size() / 1048576.0);
  ProgressPrinter progress(show);
  const std::string target = "/v1/devices/" + *device + "/batches" + query.str();
  auto key = idempotency_key(a, target, *data);
  if (auto* f = std::get_if<Failure>(&key)) return fail(f->status, f->reason);
  const HttpResult r = http->post(target, *data, "text/csv", std::ref(progress),
                                  std::get<std::optional<std::string>>(key));
  int status = kExitOk;
  const auto answer = expect<wire::UploadResult>(r, ctx, &status);
  if (!answer) return status;
  if (ctx.json)
    print_json(answer->doc);
  else
    std::cout << describe_upload(answer->body);
  return answer->body.calibration.accepted ? kExitOk : kExitRefused;
}

// ---- get -------------------------------------------------------------------------------------
int cmd_get(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto device = id_argument(a, "device id");
  if (!device) return kExitUsage;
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
  const auto answer = expect<wire::CalibrationFetch>(
      http->get("/v1/devices/" + *device + "/calibration" + query.str()), ctx, &status);
  if (!answer) return status;
  const wire::CalibrationFetch& fetch = answer->body;
  if (auto out = a.value("output");
      out && !write_text_file(*out, answer->doc["calibration"].dump(2) + "\n", &reason))
    return fail(kExitFailure, reason);
  if (ctx.json) {
    print_json(answer->doc);
    return kExitOk;
  }
  std::cout << *device << ": batch " << fetch.batch_id << ", recorded "
            << wire::format_rfc3339(fetch.recorded_at_us);
  // age_seconds is measured from the time asked about (at − recorded_at), not from now; it is
  // negative when --policy after or nearest picked a calibration recorded after T.
  if (fetch.at)
    std::cout << " (" << relative_time(fetch.at->age_s, "T") << " = "
              << wire::format_rfc3339(fetch.at->at_us) << ")";
  if (fetch.temperature_c)
    std::cout << ", at " << num(*fetch.temperature_c, 3)
              << " \xC2\xB0"
                 "C";
  std::cout << "\n" << describe_calibration(fetch.calibration);
  if (fetch.alignment)
    std::cout << describe_alignment(*fetch.alignment, fetch.calibration.accepted);
  return kExitOk;
}

// ---- paged lists -----------------------------------------------------------------------------
// Follows a cursor-paged list (`path` answers ?limit=&cursor= with a Page body that has
// next_cursor) until `limit` items were taken (a negative limit: every page) or the last page.
// `take(page, doc)` keeps a page's items and returns how many it held. Returns kExitOk, or the
// exit status of the first failed request; `cursor` is left at the next page (nullopt: none).
template <class Page, class Take>
int fetch_pages(Context& ctx, HttpClient& http, const std::string& path, long long limit,
                std::optional<std::string>& cursor, Take take) {
  long long taken = 0;
  cursor.reset();
  do {
    Query query;
    const long long left = limit < 0 ? wire::kMaxPageSize : limit - taken;
    query.add("limit", std::to_string(std::min<long long>(wire::kMaxPageSize, left)));
    query.add("cursor", cursor);
    int status = kExitOk;
    const auto page = expect<Page>(http.get(path + query.str()), ctx, &status);
    if (!page) return status;
    taken += take(page->body, page->doc);
    cursor = page->body.next_cursor;
  } while (cursor && (limit < 0 || taken < limit));
  return kExitOk;
}

// ---- history ---------------------------------------------------------------------------------
int cmd_history(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto device = id_argument(a, "device id");
  if (!device) return kExitUsage;
  long long limit = kDefaultHistoryLimit;
  if (auto l = a.value("limit")) {
    const auto v = parse_integer(*l);
    if (!v || *v < 1) return fail(kExitUsage, "--limit must be a positive integer");
    limit = *v;
  }
  if (a.flag("all")) limit = -1;
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  std::vector<wire::CalibrationSummary> items;
  json raw_items = json::array();  // as received, for --json
  std::optional<std::string> cursor;
  const int status = fetch_pages<wire::HistoryPage>(
      ctx, *http, "/v1/devices/" + *device + "/calibrations", limit, cursor,
      [&](const wire::HistoryPage& page, const json& doc) {
        items.insert(items.end(), page.items.begin(), page.items.end());
        for (const auto& item : doc["items"]) raw_items.push_back(item);
        return static_cast<long long>(page.items.size());
      });
  if (status != kExitOk) return status;
  if (ctx.json) {
    print_json(json{{"device_id", *device},
                    {"items", raw_items},
                    {"next_cursor", cursor ? json(*cursor) : json(nullptr)}});
    return kExitOk;
  }
  Table t({"BATCH", "RECORDED", "ACCEPTED", "MODEL", "RMSE", "FIELD", "TEMP", "OFFSET", "REASONS"});
  for (const wire::CalibrationSummary& i : items) {
    const auto& n = i.numbers;
    t.add({std::to_string(i.batch_id), wire::format_rfc3339(i.recorded_at_us),
           bool_text(i.accepted), i.model, n ? with_unit(num(i.rmse, 3), n->unit) : num(i.rmse, 3),
           n ? with_unit(num(n->field_strength), n->unit) : "-", temperature_text(i.temperature_c),
           n ? with_unit(vec(n->offset), n->unit) : "-", reasons_text(i.reasons)});
  }
  std::cout << t.render();
  if (cursor) std::cout << "(more: --limit N or --all)\n";
  return kExitOk;
}

// ---- devices ---------------------------------------------------------------------------------
int cmd_devices(Context& ctx) {
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  std::vector<wire::DeviceEntry> devices;
  json raw_devices = json::array();  // as received, for --json
  std::optional<std::string> cursor;
  const int status = fetch_pages<wire::DeviceList>(
      ctx, *http, "/v1/devices", -1, cursor, [&](const wire::DeviceList& page, const json& doc) {
        devices.insert(devices.end(), page.devices.begin(), page.devices.end());
        for (const auto& device : doc["devices"]) raw_devices.push_back(device);
        return static_cast<long long>(page.devices.size());
      });
  if (status != kExitOk) return status;
  if (ctx.json) {
    print_json(json{{"devices", raw_devices}, {"next_cursor", nullptr}});
    return kExitOk;
  }
  Table t({"DEVICE", "BATCHES", "ACCEPTED", "LAST UPLOAD", "CURRENT", "RMSE", "FIELD"});
  for (const wire::DeviceEntry& d : devices) {
    const auto& cur = d.current;
    const auto* numbers = cur && cur->numbers ? &*cur->numbers : nullptr;
    t.add({d.device_id, std::to_string(d.batches), std::to_string(d.accepted_batches),
           time_text(d.last_upload_us), cur ? "batch " + std::to_string(cur->batch_id) : "none",
           !cur      ? "-"
           : numbers ? with_unit(num(cur->rmse, 3), numbers->unit)
                     : num(cur->rmse, 3),
           numbers ? with_unit(num(numbers->field_strength), numbers->unit) : "-"});
  }
  std::cout << t.render();
  return kExitOk;
}

// ---- drift -----------------------------------------------------------------------------------
int cmd_drift(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto device = id_argument(a, "device id");
  if (!device) return kExitUsage;
  for (const char* t : {"since", "until"})
    if (auto v = a.value(t); v && !wire::parse_rfc3339(*v))
      return fail(kExitUsage, std::string("--") + t + " must be an RFC 3339 time");
  if (auto l = a.value("last"); l && !(parse_integer(*l) && *parse_integer(*l) >= 1))
    return fail(kExitUsage, "--last must be a positive integer");
  if (auto m = a.value("max-age"); m && !(parse_double(*m) && *parse_double(*m) > 0))
    return fail(kExitUsage, "--max-age must be a positive number of seconds");
  if (auto f = check_temperature(a)) return fail(f->status, f->reason);
  Query query;
  query.add("since", a.value("since"));
  query.add("until", a.value("until"));
  query.add("last", a.value("last"));
  query.add("max_age", a.value("max-age"));
  query.add("temperature_c", a.value("temperature"));
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  int status = kExitOk;
  const auto answer = expect<wire::DriftAnswer>(
      http->get("/v1/devices/" + *device + "/drift" + query.str()), ctx, &status);
  if (!answer) return status;
  if (ctx.json) {
    print_json(answer->doc);
    return kExitOk;
  }
  const DriftReport& report = answer->body.report;
  Table t({"BATCH", "RECORDED", "OFFSET", "OFFSET 1\xCF\x83", "RADII", "FIELD", "RMSE", "TEMP"});
  for (const wire::DriftSeriesPoint& s : answer->body.series)
    t.add({std::to_string(s.batch_id), wire::format_rfc3339(s.recorded_at_us),
           with_unit(vec(s.offset), s.unit), with_unit(vec(s.offset_std, 2), s.unit),
           with_unit(vec(s.radii), s.unit), with_unit(num(s.field_strength), s.unit),
           with_unit(num(s.rmse, 3), s.unit), temperature_text(s.temperature_c)});
  std::cout << t.render();
  const std::string unit = unit_text(report.unit);
  std::cout << "in " << unit << "; " << report.count << " calibrations analysed";
  if (report.left_out_units > 0)
    std::cout << ", " << report.left_out_units << " of the other unit family left out";
  if (report.left_out_temperature > 0)
    std::cout << ", " << report.left_out_temperature
              << " without temperature left out (offsets compared thermally compensated)";
  std::cout << "\n";
  if (report.thermally_compensated && report.thermal)
    std::cout << "offsets compared at " << num(report.thermal->reference_c, 3)
              << " \xC2\xB0"
                 "C (thermal model of order "
              << report.thermal->order << ")\n";
  if (const auto& rep = report.repeatability)
    std::cout << "repeatability over " << report.count << " calibrations (RMSE): offset "
              << vec(rep->offset_rmse, 3) << ", radii " << vec(rep->radii_rmse, 3) << ", field "
              << num(rep->field_rmse, 3) << "; modelled 1\xCF\x83 offset "
              << vec(rep->offset_total_std, 3) << " " << unit << "\n";
  std::cout << "session scatter \xCF\x84: offset " << num(report.offset_scatter.tau, 3)
            << ", radii " << num(report.radii_scatter.tau, 3) << " " << unit << " (prior "
            << num(report.offset_scatter.prior_tau, 3) << ", history "
            << num(report.offset_scatter.history_tau, 3) << ", "
            << num(report.offset_scatter.dof, 3) << " dof)\n";
  if (const auto& step = report.step)
    std::cout << "step test: newest vs " << step->reference_count << " earlier"
              << (step->against_trend ? " (their trend line)" : "") << ", D\xC2\xB2 "
              << num(step->change.mahalanobis_squared, 3) << " (radii "
              << num(step->change.radii_mahalanobis_squared, 3) << ") against "
              << num(step->change.bound, 3) << "\n";
  if (const auto& trend = report.trend)
    std::cout << "trend test over " << trend->count << " calibrations, " << num(trend->span_days, 3)
              << " days: offset " << vec(trend->offset_slope_per_day, 3) << " " << unit
              << "/day, \xCF\x87\xC2\xB2 " << num(trend->offset_chi2, 3) << " (radii "
              << num(trend->radii_chi2, 3) << ") against " << num(trend->bound, 3)
              << (trend->detected ? ": detected" : "") << "\n";
  if (const auto& change = report.latest_change)
    std::cout << "latest change: offset " << vec(change->offset_delta, 3) << ", Mahalanobis "
              << num(change->mahalanobis, 3) << ", radii " << vec(change->radii_delta, 3) << "\n";
  if (const auto& baseline = report.baseline_change)
    std::cout << "since the oldest in the window: offset " << vec(baseline->offset_delta, 3)
              << ", Mahalanobis " << num(baseline->mahalanobis, 3) << "\n";
  // The analysis' reason starts with the verdict word ("recalibrate: …"); say it once.
  const std::string verdict(to_string(report.verdict));
  std::string why = report.reason;
  if (why.rfind(verdict + ": ", 0) == 0) why.erase(0, verdict.size() + 2);
  std::cout << "verdict: " << verdict << " - " << why << "\n";
  if (report.stale) std::cout << "stale: " << join(report.stale_notes, "; ") << "\n";
  return kExitOk;
}

// ---- thermal ---------------------------------------------------------------------------------
// The unit of coefficient k: unit/°Cᵏ.
std::string coefficient_unit(const std::string& unit, std::size_t k) {
  static const char* const kPowers[] = {"",
                                        "/\xC2\xB0"
                                        "C",
                                        "/\xC2\xB0"
                                        "C\xC2\xB2",
                                        "/\xC2\xB0"
                                        "C\xC2\xB3"};
  return unit + (k < std::size(kPowers) ? kPowers[k] : "");
}

int cmd_thermal(Context& ctx) {
  const auto device = id_argument(ctx.args, "device id");
  if (!device) return kExitUsage;
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  int status = kExitOk;
  const auto answer =
      expect<wire::ThermalAnswer>(http->get("/v1/devices/" + *device + "/thermal"), ctx, &status);
  if (!answer) return status;
  if (ctx.json) {
    print_json(answer->doc);
    return kExitOk;
  }
  const ThermalModel& m = answer->body.model;
  if (!m.identified) {
    std::cout << *device << ": no thermal model: " << m.reason << "\n";
    return kExitOk;
  }
  const std::string unit = unit_text(m.unit);
  std::cout << *device << ": offset(T) = sum of b_k (T - " << num(m.reference_c, 4)
            << " \xC2\xB0"
               "C)^k, order "
            << m.order << ", from " << m.calibrations << " calibrations over "
            << num(m.range_c[0], 4) << " to " << num(m.range_c[1], 4)
            << " \xC2\xB0"
               "C\n";
  Table t({"TERM", "UNIT", "X \xC2\xB1 1\xCF\x83", "Y \xC2\xB1 1\xCF\x83", "Z \xC2\xB1 1\xCF\x83"});
  for (std::size_t k = 0; k < m.coefficients.size(); ++k) {
    std::vector<std::string> row = {"b" + std::to_string(k), coefficient_unit(unit, k)};
    for (int a = 0; a < 3; ++a) {
      const double sigma = k < m.coefficients_std.size() ? m.coefficients_std[k][a] : 0.0;
      row.push_back(num(m.coefficients[k][a], 4) + " \xC2\xB1 " + num(sigma, 2));
    }
    t.add(row);
  }
  std::cout << t.render();
  std::cout << "residual rms " << vec(m.residual_rms, 3) << " " << unit << "; session scatter "
            << num(m.scatter.tau, 3) << " " << unit << "\n";
  if (m.without_temperature > 0 || m.left_out_units > 0)
    std::cout << "left out: " << m.without_temperature << " without temperature, "
              << m.left_out_units << " of the other unit family\n";
  std::cout << m.reason << "\n";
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
  if (auto f = check_temperature(a)) return fail(f->status, f->reason);
  const auto temperature = a.value("temperature");
  if (auto f = check_frame(a)) return fail(f->status, f->reason);
  const Frame frame = a.value("frame") == "imu" ? Frame::imu : Frame::mag;
  std::optional<AppliedCalibration> cal;
  std::string source, note;
  if (file) {
    const auto text_doc = read_file(*file, &reason);
    if (!text_doc) return fail(kExitFailure, reason);
    const auto doc = json::parse(*text_doc, nullptr, false);
    if (doc.is_discarded()) return fail(kExitFailure, *file + ": not valid JSON");
    cal = calibration_from_doc(doc, &reason);
    if (!cal) return fail(kExitFailure, *file + ": " + reason);
    source = *file;
    if (temperature)
      note =
          "; --temperature ignored: a calibration file is applied as given (only the server "
          "holds the device's thermal model)";
  } else {
    const auto device = id_argument(a, "device id");
    if (!device) return kExitUsage;
    if (auto t = a.value("at"); t && !wire::parse_rfc3339(*t))
      return fail(kExitUsage, "--at must be an RFC 3339 time such as 2026-12-14T03:00:00Z");
    Query query;
    query.add("at", a.value("at"));
    query.add("temperature_c", temperature);
    HttpClient* http = ctx.http();
    if (!http) return kExitUsage;
    int status = kExitOk;
    const auto answer = expect<wire::CalibrationFetch>(
        http->get("/v1/devices/" + *device + "/calibration" + query.str()), ctx, &status);
    if (!answer) return status;
    cal = AppliedCalibration{answer->body.calibration, answer->body.alignment};
    source = *device + " batch " + std::to_string(answer->body.batch_id);
    if (const auto& th = answer->body.thermal)
      note = ", offset compensated to " + num(th->temperature_c, 4) +
             " \xC2\xB0"
             "C (\xC2\xB1" +
             with_unit(vec(th->offset_std, 2), th->unit) + " 1\xCF\x83" +
             (th->extrapolated ? ", extrapolated beyond the calibrated range" : "") + ")";
  }
  // Checked before anything is read or written: a refusal leaves the output empty. The shared
  // rules (magcal/alignment.hpp): a refused calibration is applied in no frame — a file can hold
  // one (fit --output, a saved upload answer) although the server hands out accepted ones only —
  // and the IMU frame needs an identified alignment too (docs/alignment.md "The rule").
  if (frame == Frame::mag)
    if (auto refused = refused_calibration_problem(cal->calibration, source))
      return fail(kExitRefused, *refused);
  Mat3 matrix = cal->calibration.soft_iron;
  if (frame == Frame::imu) {
    if (auto problem = imu_frame_problem(cal->calibration, cal->alignment, source))
      return fail(kExitRefused, "--frame imu: " + problem->detail);
    matrix = imu_matrix(cal->alignment->matrix, cal->calibration.soft_iron);
    note += " in the accelerometer (IMU) frame (axis map " + cal->alignment->axis_map +
            ", misalignment " + num(cal->alignment->misalignment_deg, 3) + "\xC2\xB0)";
  }
  const auto result = apply_stream(0, 1, matrix, cal->calibration.offset, options);
  if (const auto* e = std::get_if<ApplyError>(&result))
    return fail(kExitFailure, "stdin " + e->message);
  if (!ctx.quiet)
    std::fprintf(stderr, "calibrated %llu rows with %s%s\n",
                 static_cast<unsigned long long>(std::get<ApplyStats>(result).rows), source.c_str(),
                 note.c_str());
  return kExitOk;
}

// ---- suits -----------------------------------------------------------------------------------
namespace {

// Why a suit member without an accepted calibration is not ready: the server's reason ("no
// accepted calibration") followed by what its newest batch says: " - batch 7 refused:
// insufficient_coverage" or " - no batch uploaded yet". The suit route does not carry refusal
// reasons; the device's history does (one page of one item). When the history cannot be read,
// the server's reason stands alone.
std::string uncalibrated_reason(HttpClient& http, const std::string& device_id,
                                const std::string& server_reason) {
  const HttpResult r = http.get("/v1/devices/" + device_id + "/calibrations?limit=1");
  wire::HistoryPage page;
  std::string ignored;
  if (r.status == 404 ||
      (r.status == 200 && wire::from_json(json::parse(r.body, nullptr, false), &page, &ignored) &&
       page.items.empty()))
    return server_reason + " - no batch uploaded yet";
  if (r.status != 200 || page.items.empty() || page.items.front().accepted) return server_reason;
  const wire::CalibrationSummary& newest = page.items.front();
  const std::string reasons = reasons_text(newest.reasons);
  return server_reason + " - batch " + std::to_string(newest.batch_id) + " refused" +
         (reasons.empty() ? std::string() : ": " + reasons);
}

}  // namespace

int cmd_suit_get(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto suit = id_argument(a, "suit id");
  if (!suit) return kExitUsage;
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  int status = kExitOk;
  if (a.flag("members")) {
    const auto answer = expect<wire::SuitBody>(http->get("/v1/suits/" + *suit), ctx, &status);
    if (!answer) return status;
    if (ctx.json) {
      print_json(answer->doc);
      return kExitOk;
    }
    Table t({"DEVICE", "NAME"});
    for (const wire::SuitMember& m : answer->body.devices) t.add({m.device_id, m.name});
    std::cout << t.render();
    return kExitOk;
  }
  const auto answer =
      expect<wire::SuitCalibration>(http->get("/v1/suits/" + *suit + "/calibration"), ctx, &status);
  if (!answer) return status;
  if (auto out = a.value("output");
      out && !write_text_file(*out, answer->doc.dump(2) + "\n", &reason))
    return fail(kExitFailure, reason);
  // A suit that is not ready gates a take like a refused `suit upload`: exit 4, --json included.
  const int verdict_status = answer->body.ready ? kExitOk : kExitRefused;
  if (ctx.json) {
    print_json(answer->doc);
    return verdict_status;
  }
  std::size_t n_ready = 0;
  Table t({"DEVICE", "NAME", "READY", "BATCH", "RECORDED", "RMSE", "REASON"});
  for (const wire::SuitMemberCalibration& d : answer->body.devices) {
    n_ready += d.ready;
    std::string why = d.reason.value_or("-");
    if (!d.ready && !d.calibration) why = uncalibrated_reason(*http, d.device_id, why);
    t.add({d.device_id, d.name, d.ready ? "yes" : "NO",
           d.batch_id ? std::to_string(*d.batch_id) : "-", time_text(d.recorded_at_us),
           d.calibration ? with_unit(num(d.calibration->rmse, 3), d.calibration->unit) : "-", why});
  }
  std::cout << "suit " << *suit << ": " << (answer->body.ready ? "READY" : "NOT READY") << " ("
            << n_ready << " of " << answer->body.devices.size() << " devices calibrated)\n"
            << t.render();
  return verdict_status;
}

int cmd_suit_put(Context& ctx) {
  const auto& a = ctx.args;
  std::string reason;
  const auto suit = id_argument(a, "suit id");
  if (!suit) return kExitUsage;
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
  const auto answer = expect<wire::SuitBody>(
      http->put("/v1/suits/" + *suit, json{{"devices", devices}}.dump(), "application/json"), ctx,
      &status);
  if (!answer) return status;
  if (ctx.json)
    print_json(answer->doc);
  else
    std::cout << "suit " << *suit << ": " << answer->body.devices.size() << " devices\n";
  return kExitOk;
}

int cmd_suit_delete(Context& ctx) {
  const auto suit = id_argument(ctx.args, "suit id");
  if (!suit) return kExitUsage;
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
  const auto suit = id_argument(a, "suit id");
  if (!suit) return kExitUsage;
  if (auto f = check_fit_options(a, nullptr)) return fail(f->status, f->reason);
  json body = json::object();
  if (auto t = a.value("recorded-at")) body["recorded_at"] = *t;
  if (auto c = a.value("temperature")) body["temperature_c"] = *parse_double(*c);
  if (auto u = a.value("unit")) body["unit"] = *u;
  if (auto m = a.value("model")) body["model"] = *m;
  if (auto c = a.value("accel-convention")) body["accel_convention"] = *c;
  bool any_accel = false;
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
    const auto recording = load_recording(path, *data, &reason);
    if (!recording) return fail(kExitFailure, reason);
    const auto rows = [](const std::vector<Vec3>& vectors) {
      json out = json::array();
      for (const auto& v : vectors) out.push_back({v[0], v[1], v[2]});
      return out;
    };
    batches[*id] = json{{"samples", rows(recording->magnetometer)}};
    if (!recording->accel.empty()) {
      batches[*id]["accel"] = rows(recording->accel);
      any_accel = true;
    }
  }
  if (a.value("accel-convention") && !any_accel)
    return fail(kExitUsage,
                "--accel-convention needs accelerometer columns, but no file has them (a "
                "6-column file starts with the header mx,my,mz,ax,ay,az)");
  body["batches"] = std::move(batches);
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  const std::string payload = body.dump();
  const bool show = !ctx.quiet && payload.size() > kProgressThresholdBytes;
  ProgressPrinter progress(show);
  int status = kExitOk;
  const std::string target = "/v1/suits/" + *suit + "/batches";
  auto key = idempotency_key(a, target, payload);
  if (auto* f = std::get_if<Failure>(&key)) return fail(f->status, f->reason);
  const auto answer = expect<wire::SuitUploadAnswer>(
      http->post(target, payload, "application/json", std::ref(progress),
                 std::get<std::optional<std::string>>(key)),
      ctx, &status);
  if (!answer) return status;
  Table t({"DEVICE", "BATCH", "VERDICT", "COVERAGE", "RMSE", "OFFSET 1\xCF\x83"});
  for (const wire::UploadResult& d : answer->body.devices) {
    const Calibration& cal = d.calibration;
    t.add({d.device_id, std::to_string(d.batch_id),
           cal.accepted ? "accepted" : "refused: " + reasons_text(cal.reasons), coverage_text(cal),
           with_unit(num(cal.rmse, 3), cal.unit),
           with_unit(vec(cal.uncertainty.offset_std, 2), cal.unit)});
  }
  if (ctx.json)
    print_json(answer->doc);
  else
    std::cout << "suit " << *suit << ": " << (answer->body.ready ? "READY" : "NOT READY") << "\n"
              << t.render();
  return answer->body.all_accepted ? kExitOk : kExitRefused;
}

// ---- export, suit export -----------------------------------------------------------------------
namespace {

// The exporter's options shared by both export commands (the server checks their values against
// the target; here only that numbers are numbers, and the frame, whose names are this client's
// too: apply's --frame). Fills `query`.
std::optional<Failure> export_query(const ParsedArgs& a, Query* query) {
  const auto target = a.value("target");
  if (!target) return Failure{kExitUsage, "--target is required (e.g. --target ardupilot)"};
  query->add("target", target);
  if (auto f = check_frame(a)) return f;
  query->add("frame", a.value("frame"));
  for (const char* name : {"instance", "mavlink-system-id", "mavlink-component-id"}) {
    const auto v = a.value(name);
    if (v && !parse_integer(*v))
      return Failure{kExitUsage, std::string("--") + name + " must be an integer"};
  }
  if (auto v = a.value("counts-per-ut"); v && !parse_double(*v))
    return Failure{kExitUsage, "--counts-per-ut must be a number"};
  query->add("instance", a.value("instance"));
  query->add("counts_per_ut", a.value("counts-per-ut"));
  query->add("mavlink_system_id", a.value("mavlink-system-id"));
  query->add("mavlink_component_id", a.value("mavlink-component-id"));
  return std::nullopt;
}

// Whether a failed export is the server's refusal under the IMU-frame rule (magcal/alignment.hpp
// imu_frame_problem; members-without-alignment names the members it refuses): the calibration
// cannot give the field in the IMU frame, exit 4 as for `apply --frame imu`. What the target
// cannot hold (alignment-not-representable) is an exporter refusal like the others, exit 1.
bool imu_frame_refused(const HttpResult& r) {
  if (r.status != 422) return false;
  wire::ProblemBody problem;
  std::string ignored;
  if (!wire::from_json(json::parse(r.body, nullptr, false), &problem, &ignored)) return false;
  const std::string_view slug = wire::problem_slug(problem);
  for (ImuFrameRefusal code :
       {ImuFrameRefusal::no_alignment, ImuFrameRefusal::alignment_not_identified,
        ImuFrameRefusal::refused_calibration})
    if (slug == to_string(code)) return true;
  return slug == "members-without-alignment";
}

// Writes an exported file to --output (or stdout, byte for byte) and what the target loses to
// stderr, one "magcal: lost: …" line each (suppressed by --quiet).
int deliver_export(Context& ctx, const HttpResult& r) {
  if (r.status != 200)
    return fail(imu_frame_refused(r) ? kExitRefused : failure_status(r),
                describe_failure(r, ctx.server.url));
  if (!ctx.quiet)
    for (const std::string& lost : r.export_lost) print_error("lost: " + lost);
  std::string reason;
  if (auto out = ctx.args.value("output")) {
    if (!write_text_file(*out, r.body, &reason)) return fail(kExitFailure, reason);
    if (!ctx.quiet) std::cerr << "magcal: wrote " << *out << " (" << r.body.size() << " bytes)\n";
    return kExitOk;
  }
  std::cout.write(r.body.data(), static_cast<std::streamsize>(r.body.size()));
  std::cout.flush();
  return std::cout ? kExitOk : fail(kExitFailure, "cannot write the export to stdout");
}

}  // namespace

int cmd_export(Context& ctx) {
  const auto& a = ctx.args;
  const auto device = id_argument(a, "device id");
  if (!device) return kExitUsage;
  Query query;
  if (auto failure = export_query(a, &query)) return fail(failure->status, failure->reason);
  if (auto t = a.value("at"); t && !wire::parse_rfc3339(*t))
    return fail(kExitUsage, "--at must be an RFC 3339 time such as 2026-12-14T03:00:00Z");
  if (auto p = a.value("policy"); p && *p != "before" && *p != "after" && *p != "nearest")
    return fail(kExitUsage, "--policy must be before, after or nearest");
  if (auto v = a.value("device-id-param"); v && !parse_integer(*v))
    return fail(kExitUsage, "--device-id-param must be an integer");
  if (auto f = check_temperature(a)) return fail(f->status, f->reason);
  query.add("at", a.value("at"));
  query.add("policy", a.value("policy"));
  // The calibration compensated to C by the device's thermal model, as `apply --temperature`
  // fetches it; the route's refusals (no-thermal-model, temperature-out-of-range, …) are server
  // errors, exit 1.
  query.add("temperature_c", a.value("temperature"));
  query.add("device_id_param", a.value("device-id-param"));
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  return deliver_export(ctx,
                        http->get("/v1/devices/" + *device + "/calibration/export" + query.str()));
}

int cmd_suit_export(Context& ctx) {
  const auto& a = ctx.args;
  const auto suit = id_argument(a, "suit id");
  if (!suit) return kExitUsage;
  Query query;
  if (auto failure = export_query(a, &query)) return fail(failure->status, failure->reason);
  if (a.flag("skip-uncalibrated")) query.add("skip_uncalibrated", std::string("true"));
  HttpClient* http = ctx.http();
  if (!http) return kExitUsage;
  return deliver_export(ctx, http->get("/v1/suits/" + *suit + "/calibration/export" + query.str()));
}

}  // namespace magcal::cli
