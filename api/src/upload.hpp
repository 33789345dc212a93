// upload.hpp — the one upload pipeline behind POST /v1/devices/{id}/batches and
// POST /v1/suits/{id}/batches (private to api/src).
//
//   parse      the route turns its body into an Upload (requests.hpp: one SampleInput per
//              device); every client mistake is a 4xx before anything else runs;
//   fit        fit_batch() for each item — in parallel when there are several; a FitError (input
//              that cannot be fitted at all) refuses the whole upload with 422 and stores nothing;
//              a refused calibration (accepted == false) is stored with its reasons, so history
//              shows failed attempts, but storage never makes it current. With accelerometer
//              samples the fit is fit_aligned() (magcal/alignment.hpp): the magnetometer fit,
//              then the alignment, and the calibration's document gains `alignment`. Its verdict
//              rule is the engine's: the calibration is judged alone, so an alignment that is not
//              identified never refuses the batch or stops it becoming current — the document
//              says why in alignment.identified / reasons / notes;
//   previous   each device's drift window (drift.hpp), read before the insert, and its current
//              calibration (the window's newest, same read): the drift verdict judges the new
//              calibration against that history;
//   rows       batch_rows() turns each item and its calibration into storage's NewBatch +
//              NewCalibration (the stored calibration document is wire::to_json's, with the
//              alignment; the accelerometer samples are stored with the batch);
//   insert     all items in one transaction (Database::insert_batches): all or nothing, and
//              acknowledged only once the commit is durable (group commit, fsync);
//   invalidate each device's cached current-calibration answer — also after a failed insert:
//              cheap, and never leaves a stale answer;
//   answer     one wire::UploadResult per item: batch id, whether it became current (the insert
//              says: storage::BatchRef::current, no read after it), the drift
//              verdict over the device's history (the verdict GET …/drift gives), the calibration.
//
// Where coming features go, each in one place: a thermal-compensated offset is computed in
// fit_batch() from the input's temperature_c; an Idempotency-Key is a member of Upload, looked up
// before the fit and stored by the same insert (idempotency.hpp); a second storage backend is
// another storage::Database — the pipeline only uses its interface.
#pragma once

#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "handlers.hpp"
#include "idempotency.hpp"
#include "magcal/api/problem.hpp"
#include "magcal/api/requests.hpp"
#include "magcal/wire/responses.hpp"

namespace magcal::api {

// One device's batch of an upload, as parsed from the request.
struct UploadItem {
  std::string device_id;
  SampleInput input;
};

// An upload: one device's batch, or one batch per member of a suit; stored all or nothing.
struct Upload {
  std::vector<UploadItem> items;       // at least one
  std::optional<std::string> suit_id;  // set for a suit upload (stored with each batch)
  // The Idempotency-Key to store with the batches, or the batches a keyed upload already stored
  // (answered for without storing anything; one per item, in order). See idempotency.hpp.
  KeyedUpload keyed;
};

// The fit of one batch: its calibration and, when the batch carried accelerometer samples, its
// alignment.
struct BatchFit {
  Calibration calibration;
  std::optional<Alignment> alignment;
};
using BatchFitResult = std::variant<BatchFit, FitError>;

// The fit of one batch, exactly as POST /v1/fit runs it: fit() for magnetometer samples alone,
// fit_aligned() with the input's accel_convention when accel is given. Takes a parsed input
// (accel empty or parallel); returns the fit or the engine's FitError; never throws for bad input.
BatchFitResult fit_batch(const SampleInput& input);
// Counts the fit in /metrics.
void count_fit(ServiceContext& context, const BatchFitResult& result);

// Runs the pipeline above.
//   takes    the service context and a parsed upload (ids already valid);
//   returns  one UploadResult per item, in order — or the Problem that refused the whole upload
//            (422 for an item that cannot be fitted, naming the device in a suit upload; 503 and
//            friends for storage failures; 409 idempotency-key-in-flight when the key was stored
//            meanwhile by another request); nothing is stored then.
std::variant<std::vector<wire::UploadResult>, Problem> run_upload(ServiceContext& context,
                                                                  Upload upload);

}  // namespace magcal::api
