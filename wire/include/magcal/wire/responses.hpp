// magcal/wire/responses.hpp — every response body magcald sends, as a type with its to_json and
// from_json: the server renders with these, the CLI and the tests decode with them, so the two
// sides cannot disagree about a shape without the compiler or a test noticing
// (docs/api-contract.md describes each; api/openapi.json is the machine-readable form).
//
// Encoding: to_json(x) → the JSON value (members in nlohmann's key order); times as RFC 3339
// text, absent optionals as null where the contract has the member, non-finite numbers as null
// (JSON cannot spell them).
// Decoding: from_json(doc, &x, &error) → true with *x filled, or false with *error naming the
// member that is missing or of the wrong type. Unknown members are ignored (a server may be newer
// than its client); every access checks the type first, so a hostile document cannot throw.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "magcal/alignment.hpp"
#include "magcal/drift.hpp"
#include "magcal/fit.hpp"
#include "magcal/thermal.hpp"

namespace magcal::wire {

// Most items one page or window may hold: GET …/calibrations?limit= and GET …/drift?last= take
// 1..kMaxPageSize (storage's history bound; clients page with the cursor beyond it).
inline constexpr int kMaxPageSize = 1000;

// ---- problem+json (RFC 9457)
// ---------------------------------------------------------------------
struct ProblemBody {
  std::string type;  // https://magcald.dev/problems/<slug>
  std::string title;
  int status = 500;
  std::string detail;
  std::string instance;    // the request path
  std::string request_id;  // empty: not sent
};
// The slug: what follows the last '/' of `type` ("invalid-samples").
std::string_view problem_slug(const ProblemBody& problem);

// ---- GET /healthz, GET /readyz ------------------------------------------------------------------
struct StatusBody {
  std::string status;  // "ok" | "ready"
  // /readyz only: whether the database takes writes right now. false: uploads get 503 (disk
  // full, read-only file or folder, PostgreSQL standby) while reads are still served.
  std::optional<bool> writable;
};

// ---- uploads: POST /v1/devices/{id}/batches, each entry of POST /v1/suits/{id}/batches ---------
// The drift verdict of a new calibration against the device's previous current one.
struct UploadDrift {
  DriftVerdict verdict = DriftVerdict::stable;
  std::string reason;
  std::optional<double> mahalanobis;        // of the offset change; null without a previous
  std::optional<int64_t> against_batch_id;  // the previous current calibration's batch
  // Calibrations the verdict is about: the device's drift window (that of GET …/drift) with the
  // new one, after the unit and temperature rules.
  std::size_t compared = 0;
  // The alignment's part of the verdict (rule 7 of magcal/drift.hpp), when the new calibration
  // has an identified alignment.
  std::optional<AlignmentDrift> alignment{};
};

struct UploadResult {
  int64_t batch_id = 0;
  std::string device_id;
  int64_t recorded_at_us = 0;
  int64_t created_at_us = 0;
  std::optional<double> temperature_c;
  bool current = false;              // this batch is now the device's current calibration
  std::optional<UploadDrift> drift;  // null for a refused calibration
  // The verdict is calibration.accepted / calibration.reasons; the answer repeats both at the top
  // level ("accepted", "reasons") so a client need not open the document for them.
  Calibration calibration;
  // Rendered as calibration.alignment when the batch carried accelerometer samples, and read
  // back from there by from_json.
  std::optional<Alignment> alignment;
};

struct NotReady {
  std::string device_id;
  std::string reason;
};

struct SuitUploadAnswer {
  std::string suit_id;
  bool ready = false;         // every member has a usable current calibration after the upload
  bool all_accepted = false;  // every batch of this upload was accepted
  std::vector<UploadResult> devices;
  std::vector<NotReady> not_ready;
};

// ---- GET /v1/devices/{id}/calibration -----------------------------------------------------------
// Only with ?at=: the time asked about, the policy used and at − recorded_at. (At namespace scope,
// not nested: a nested struct with member initialisers is not default-constructible for
// std::optional until its enclosing class is complete, which clang enforces.)
struct FetchAt {
  int64_t at_us = 0;
  std::string policy = "before";
  double age_s = 0.0;
};

// Only with ?temperature_c=: the calibration's offset compensated to that temperature by the
// device's thermal model (magcal/thermal.hpp). The document's `offset` is then `offset` below; the
// stored one is `uncompensated_offset`.
struct FetchThermal {
  double temperature_c = 0.0;
  Vec3 offset_at_reference{};   // the calibration's offset brought to reference_c
  Vec3 offset_std{};            // 1σ of the compensated offset
  bool extrapolated = false;    // within the margin beyond the model's range_c
  Vec3 uncompensated_offset{};  // the offset as fitted, at the calibration's own temperature
  std::optional<double> calibration_temperature_c;
  double reference_c = 0.0;  // the model's T₀
  int order = 0;             // the model's polynomial order
  Unit unit = Unit::microtesla;
};

struct CalibrationFetch {
  std::string device_id;
  int64_t batch_id = 0;
  int64_t recorded_at_us = 0;
  int64_t created_at_us = 0;
  std::optional<double> temperature_c;
  bool accepted = true;
  using At = FetchAt;
  std::optional<At> at;
  std::optional<std::string> suit_id;
  // The batch's `meta` object as uploaded (the same JSON value; members in name order, no
  // insignificant whitespace); {} when none was sent.
  nlohmann::json meta = nlohmann::json::object();
  std::optional<FetchThermal> thermal;
  Calibration calibration;
  // calibration.alignment: present when the batch carried accelerometer samples.
  std::optional<Alignment> alignment;
};
// The server's rendering: the fetch's members and, as its calibration, `calibration_document` (a
// document to_json(Calibration) wrote, e.g. the stored one) verbatim — sent exactly as stored and
// not parsed per fetch. Takes the fetch (its `calibration` is not read) and the document text;
// returns the body text, equal as JSON to to_json(fetch) when the document is
// to_json(fetch.calibration, fetch.alignment).
std::string render_calibration_fetch(const CalibrationFetch& fetch,
                                     std::string_view calibration_document);

// ---- GET /v1/devices/{id}/calibrations (items), GET /v1/devices (current) ----------------------
// The numbers a summary shows of a calibration document (namespace scope: see FetchAt).
struct SummaryNumbers {
  Vec3 offset{};
  Vec3 radii{};
  double field_strength = 0.0;
  double rmse_pct = 0.0;
  Vec3 offset_std{};
  Vec3 radii_std{};
  double coverage_fraction = 0.0;
  Unit unit = Unit::microtesla;
  // The calibration's accelerometer alignment ("alignment": its summary figures), when it had one.
  std::optional<AlignmentSummary> alignment;
};

// One stored calibration, summarised. The numbers from the calibration document are present when
// the stored document reads back (always, unless the row is damaged).
struct CalibrationSummary {
  int64_t batch_id = 0;
  int64_t recorded_at_us = 0;
  int64_t created_at_us = 0;
  bool accepted = false;
  std::string model;
  double rmse = 0.0;  // NaN when unknown (sent as null)
  std::optional<double> temperature_c;
  std::vector<Reason> reasons;
  using Numbers = SummaryNumbers;
  std::optional<Numbers> numbers;  // flattened into the object (offset, radii, … at the top)
  std::optional<std::string> suit_id;
  // History items: the batch's `meta` object as uploaded (see CalibrationFetch::meta). Absent in
  // the device listing's `current`.
  std::optional<nlohmann::json> meta;
};
// The numbers a summary shows of a calibration document.
CalibrationSummary::Numbers summary_numbers(const Calibration& calibration);

struct HistoryPage {
  std::string device_id;
  std::vector<CalibrationSummary> items;  // newest first
  std::optional<std::string> next_cursor;
};

struct DeviceEntry {
  std::string device_id;
  int64_t batches = 0;
  int64_t accepted_batches = 0;
  std::optional<int64_t> last_upload_us;
  std::optional<CalibrationSummary> current;
};
struct DeviceList {
  std::vector<DeviceEntry> devices;  // ordered by device_id, byte by byte
  std::optional<std::string> next_cursor;
};

// ---- GET /v1/devices/{id}/batches/{batch}/samples (application/json) --------------------------
struct BatchSamplesBody {
  std::string device_id;
  int64_t batch_id = 0;
  std::string unit;
  std::vector<Vec3> samples;  // "count" is samples.size()
  // The accelerometer samples parallel to `samples` and their sign convention, when the batch
  // carried them ("accel", "accel_convention"; both absent otherwise).
  std::vector<Vec3> accel;
  std::optional<std::string> accel_convention;
};

// ---- GET /v1/devices/{id}/drift -----------------------------------------------------------------
struct DriftSeriesPoint {
  int64_t batch_id = 0;
  int64_t recorded_at_us = 0;
  Vec3 offset{};
  Vec3 radii{};
  double field_strength = 0.0;
  double rmse = 0.0;
  std::optional<double> temperature_c;
  Vec3 offset_std{};
  Vec3 radii_std{};
  Unit unit = Unit::microtesla;
  std::optional<AlignmentSummary> alignment{};  // "alignment", when the calibration had one
};
struct DriftAnswer {
  std::string device_id;
  DriftReport report;  // its members at the top level of the body
  // The window's calibrations comparable with the newest, converted to its unit (report.unit),
  // oldest first, as fitted (not thermally compensated).
  std::vector<DriftSeriesPoint> series;
  std::vector<int64_t> left_out_batch_ids;  // the other unit family (series.hpp), oldest first
};

// ---- GET /v1/devices/{id}/thermal --------------------------------------------------------------
// The device's thermal model; its members at the top level of the body ("identified", "order",
// "coefficients", …; "reason" always present: why not identified, or the evidence for the order).
struct ThermalAnswer {
  std::string device_id;
  ThermalModel model;
};

// ---- suits: GET/PUT /v1/suits/{id}, GET /v1/suits -----------------------------------------------
struct SuitMember {
  std::string device_id;
  std::string name;  // may be empty
};
struct SuitBody {
  std::string suit_id;
  std::vector<SuitMember> devices;
  std::optional<int64_t> updated_at_us;
};
struct SuitList {
  std::vector<SuitBody> suits;
};

// ---- GET /v1/suits/{id}/calibration -------------------------------------------------------------
struct SuitMemberCalibration {
  std::string device_id;
  std::string name;
  bool ready = false;
  std::optional<std::string> reason;  // set iff not ready
  // The member's current calibration, when it has one:
  std::optional<int64_t> batch_id;
  std::optional<int64_t> recorded_at_us;
  std::optional<double> temperature_c;
  std::optional<Calibration> calibration;
  // Its alignment block (rendered inside `calibration` as GET …/calibration has it, but without
  // the per-sample `dip_residuals_deg`: a suit answer holds every member's, and they are one entry
  // per uploaded sample), when the batch carried accelerometer samples. Read back, its
  // dip_residuals_deg is empty.
  std::optional<Alignment> alignment = std::nullopt;
};
struct SuitCalibration {
  std::string suit_id;
  bool ready = false;
  std::vector<SuitMemberCalibration> devices;
  std::vector<NotReady> not_ready;
};

// ---- encoders and decoders ---------------------------------------------------------------------
nlohmann::json to_json(const ProblemBody& body);
nlohmann::json to_json(const StatusBody& body);
nlohmann::json to_json(const UploadDrift& drift);
nlohmann::json to_json(const UploadResult& result);
nlohmann::json to_json(const NotReady& entry);
nlohmann::json to_json(const SuitUploadAnswer& answer);
nlohmann::json to_json(const CalibrationFetch& fetch);
nlohmann::json to_json(const CalibrationSummary& summary);
nlohmann::json to_json(const HistoryPage& page);
nlohmann::json to_json(const DeviceEntry& entry);
nlohmann::json to_json(const DeviceList& list);
nlohmann::json to_json(const BatchSamplesBody& body);
nlohmann::json to_json(const DriftReport& report);
nlohmann::json to_json(const DriftSeriesPoint& point);
nlohmann::json to_json(const DriftAnswer& answer);
nlohmann::json to_json(const ThermalModel& model);
nlohmann::json to_json(const ThermalAnswer& answer);
nlohmann::json to_json(const SuitBody& suit);
nlohmann::json to_json(const SuitList& list);
nlohmann::json to_json(const SuitMemberCalibration& member);
nlohmann::json to_json(const SuitCalibration& suit);
// The reasons array: stable wire names, in the calibration's order.
nlohmann::json to_json(const std::vector<Reason>& reasons);

bool from_json(const nlohmann::json& doc, ProblemBody* out, std::string* error);
bool from_json(const nlohmann::json& doc, StatusBody* out, std::string* error);
bool from_json(const nlohmann::json& doc, UploadDrift* out, std::string* error);
bool from_json(const nlohmann::json& doc, UploadResult* out, std::string* error);
bool from_json(const nlohmann::json& doc, NotReady* out, std::string* error);
bool from_json(const nlohmann::json& doc, SuitUploadAnswer* out, std::string* error);
bool from_json(const nlohmann::json& doc, CalibrationFetch* out, std::string* error);
bool from_json(const nlohmann::json& doc, CalibrationSummary* out, std::string* error);
bool from_json(const nlohmann::json& doc, HistoryPage* out, std::string* error);
bool from_json(const nlohmann::json& doc, DeviceEntry* out, std::string* error);
bool from_json(const nlohmann::json& doc, DeviceList* out, std::string* error);
bool from_json(const nlohmann::json& doc, BatchSamplesBody* out, std::string* error);
bool from_json(const nlohmann::json& doc, DriftReport* out, std::string* error);
bool from_json(const nlohmann::json& doc, DriftSeriesPoint* out, std::string* error);
bool from_json(const nlohmann::json& doc, DriftAnswer* out, std::string* error);
bool from_json(const nlohmann::json& doc, ThermalModel* out, std::string* error);
bool from_json(const nlohmann::json& doc, ThermalAnswer* out, std::string* error);
bool from_json(const nlohmann::json& doc, SuitBody* out, std::string* error);
bool from_json(const nlohmann::json& doc, SuitList* out, std::string* error);
bool from_json(const nlohmann::json& doc, SuitMemberCalibration* out, std::string* error);
bool from_json(const nlohmann::json& doc, SuitCalibration* out, std::string* error);
bool from_json(const nlohmann::json& doc, Calibration* out, std::string* error);
bool from_json(const nlohmann::json& doc, std::vector<Reason>* out, std::string* error);

}  // namespace magcal::wire
