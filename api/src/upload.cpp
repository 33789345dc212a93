// upload.cpp — the upload pipeline (see upload.hpp for its steps and why they are in this order).
#include "upload.hpp"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <thread>

#include "drift.hpp"
#include "magcal/wire.hpp"

namespace magcal::api {
namespace {

// Fits every item, on up to hardware_concurrency threads when there are several (a suit's dozen
// batches fit in about the time of one on a many-core server).
std::vector<BatchFitResult> fit_all(const std::vector<UploadItem>& items) {
  if (items.size() == 1) {  // not `return {…}`: an initializer_list would copy the whole fit
    std::vector<BatchFitResult> one;
    one.push_back(fit_batch(items.front().input));
    return one;
  }
  std::vector<std::optional<BatchFitResult>> results(items.size());
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t i = next++; i < items.size(); i = next++)
      results[i] = fit_batch(items[i].input);
  };
  // Asked once: glibc answers hardware_concurrency by reading /sys/devices/system/cpu/online.
  static const std::size_t cores = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t threads = std::min(items.size(), cores);
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  std::vector<BatchFitResult> out;
  out.reserve(results.size());
  for (auto& r : results) out.push_back(std::move(*r));
  return out;
}

struct BatchRows {
  storage::NewBatch batch;
  storage::NewCalibration calibration;
};

// The stored form of one item and its calibration. Moves the samples out of the item.
// Without a recorded_at the batch is recorded at its receive time: storage's created_at.
BatchRows batch_rows(UploadItem& item, const BatchFit& fitted,
                     const std::optional<std::string>& suit_id) {
  const Calibration& calibration = fitted.calibration;
  BatchRows rows;
  storage::NewBatch& b = rows.batch;
  b.device_id = item.device_id;
  b.samples = std::move(item.input.samples);
  if (!item.input.accel.empty()) {
    b.accel = std::move(item.input.accel);
    b.accel_convention = std::string(to_string(item.input.accel_convention));
  }
  b.unit = std::string(to_string(item.input.unit));
  b.source_format = item.input.kind == BodyKind::json ? "json" : "csv";
  b.recorded_at_us = item.input.recorded_at_us;
  b.temperature_c = item.input.temperature_c;
  b.meta_json = item.input.meta_json;
  b.suit_id = suit_id;
  storage::NewCalibration& c = rows.calibration;
  c.accepted = calibration.accepted;
  c.model = std::string(to_string(calibration.model));
  c.rmse = calibration.rmse;
  c.reasons_json = dump(wire::to_json(calibration.reasons));
  c.calibration_json = dump(wire::to_json(calibration, fitted.alignment));
  return rows;
}

// A suit upload's problem names the member it is about; a device upload's is about the one batch.
Problem about_item(Problem problem, const Upload& upload, const UploadItem& item) {
  if (upload.suit_id) problem.detail = "device '" + item.device_id + "': " + problem.detail;
  return problem;
}

}  // namespace

BatchFitResult fit_batch(const SampleInput& input) {
  const FitRequest request{input.samples, input.unit, input.model,
                           FitOptions{true, input.reference_field}};
  if (input.accel.empty()) {
    FitResult result = fit(request);
    if (auto* e = std::get_if<FitError>(&result)) return std::move(*e);
    return BatchFit{std::get<Calibration>(std::move(result)), std::nullopt};
  }
  assert(input.accel.size() == input.samples.size() && "the parsers keep accel parallel");
  AlignmentOptions options;
  options.accel_convention = input.accel_convention;
  AlignedFitResult result = fit_aligned(request, input.accel, options);
  if (auto* e = std::get_if<FitError>(&result)) return std::move(*e);
  AlignedCalibration& aligned = std::get<AlignedCalibration>(result);
  return BatchFit{std::move(aligned.calibration), std::move(aligned.alignment)};
}

void count_fit(ServiceContext& context, const BatchFitResult& result) {
  const BatchFit* fitted = std::get_if<BatchFit>(&result);
  count_fit(context, fitted ? &fitted->calibration : nullptr);
}

std::variant<std::vector<wire::UploadResult>, Problem> run_upload(ServiceContext& context,
                                                                  Upload upload) {
  assert(!upload.items.empty() && "an upload carries at least one batch");
  // fit
  std::vector<BatchFitResult> results = fit_all(upload.items);
  for (std::size_t i = 0; i < results.size(); ++i) {
    count_fit(context, results[i]);
    if (auto* e = std::get_if<FitError>(&results[i]))
      return about_item(problem_from_fit_error(*e), upload, upload.items[i]);
  }
  // A keyed upload whose batches are stored already only answers (no insert, no drift verdict).
  const bool rebuilt = upload.keyed.already_stored != nullptr;
  // previous: each device's drift window before the insert, and its current calibration — the
  // window's newest, from the same read (a rebuilt answer has no drift verdict: no read)
  std::vector<std::optional<int64_t>> previous(upload.items.size());
  std::vector<std::vector<DriftPoint>> histories(upload.items.size());
  for (std::size_t i = 0; i < upload.items.size() && !rebuilt; ++i) {
    // One less than the default window: with the new calibration the verdict is over the window
    // GET …/drift reads once it is stored.
    auto history = drift::window_points(
        context, upload.items[i].device_id,
        drift::Window{std::nullopt, std::nullopt, drift::kDefaultWindowCalibrations - 1},
        &previous[i]);
    if (auto* p = std::get_if<Problem>(&history)) return *p;
    histories[i] = std::move(std::get<std::vector<DriftPoint>>(history));
  }
  // rows
  std::vector<wire::UploadResult> answers(upload.items.size());
  std::vector<storage::NewBatch> batches;
  std::vector<storage::NewCalibration> calibrations;
  for (std::size_t i = 0; i < upload.items.size(); ++i) {
    UploadItem& item = upload.items[i];
    wire::UploadResult& answer = answers[i];
    answer.device_id = item.device_id;
    BatchFit& fitted = std::get<BatchFit>(results[i]);
    answer.temperature_c = item.input.temperature_c;
    BatchRows rows = batch_rows(item, fitted, upload.suit_id);
    answer.calibration = std::move(fitted.calibration);
    answer.alignment = std::move(fitted.alignment);
    batches.push_back(std::move(rows.batch));
    calibrations.push_back(std::move(rows.calibration));
  }
  // insert, invalidate
  assert((!rebuilt || upload.keyed.already_stored->size() == batches.size()) &&
         "a stored keyed upload has one batch per item");
  storage::Result<std::vector<storage::BatchRef>> refs;
  if (rebuilt)
    refs.value = *upload.keyed.already_stored;
  else
    refs = context.db.insert_batches(batches, calibrations, upload.keyed.store);
  for (const UploadItem& item : upload.items) context.cache.invalidate(item.device_id);
  if (!refs.ok() && upload.keyed.store && refs.status.code == storage::StatusCode::conflict)
    return Problem{
        409, "idempotency-key-in-flight",
        "another request stored this Idempotency-Key meanwhile; retry to get its answer"};
  if (!refs.ok()) return storage_failure(context, refs.status);
  // answer
  for (std::size_t i = 0; i < answers.size(); ++i) {
    wire::UploadResult& answer = answers[i];
    answer.batch_id = (*refs.value)[i].batch_id;
    answer.created_at_us = (*refs.value)[i].created_at_us;
    answer.recorded_at_us = batches[i].recorded_at_us.value_or(answer.created_at_us);
    if (!rebuilt) {
      answer.current = (*refs.value)[i].current;
    } else if (answer.calibration.accepted) {
      // A stored key's refs do not say: read it (the replay path only, never the first upload).
      auto now_current = context.db.current_calibration(answer.device_id);
      answer.current = now_current.ok() && now_current.value->batch_id == answer.batch_id;
    }
    // A rebuilt answer has no drift verdict: the calibration before the stored batch is no
    // longer the device's current one to compare with.
    if (!rebuilt)
      answer.drift = drift::upload_drift(histories[i], previous[i], answer.calibration,
                                         answer.recorded_at_us, answer.temperature_c);
  }
  return answers;
}

}  // namespace magcal::api
