// idempotency.hpp — Idempotency-Key on the upload routes (private to api/src).
//
// Semantics (IETF httpapi "The Idempotency-Key HTTP Header Field" draft):
//   - A POST /v1/devices/{id}/batches or /v1/suits/{id}/batches may carry one Idempotency-Key:
//     1–255 printable ASCII characters, bare or as a Structured Field string ("…", the draft's
//     form). Two such headers, or a malformed value → 400 invalid-idempotency-key.
//   - The key is scoped by the route and its device or suit ("device:imu-07", "suit:rig"), not by
//     token: the stored answer is derived only from the request the client sends again, and any
//     writer may upload to any device, so a per-token scope would only turn a retry through
//     another token (a rotated one) into a duplicate.
//   - First use: the upload runs and its key is stored in the same transaction as its batches
//     (storage::Database::insert_batches), with the request's fingerprint — SHA-256 of method,
//     path, query, Content-Type and body. The 201 it answered is then kept with the key.
//   - Same key, same fingerprint → the kept 201 (status, Location, body), with
//     `Idempotent-Replayed: true`; nothing is stored again. If the server stopped between the
//     commit and keeping the answer, the answer is rebuilt from the stored batches (the same body
//     fitted again — the fit is deterministic — with their ids and times; drift null).
//   - Same key, another fingerprint → 422 idempotency-key-reused (nothing stored).
//   - The key's first request still running (here, or on another replica sharing PostgreSQL) →
//     409 idempotency-key-in-flight; retry later.
//   - Keys are kept storage::kIdempotencyKeyLifetimeUs (24 h); later the key is new again. Expired
//     keys are swept at most once a minute, a bounded number per short transaction.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "handlers.hpp"
#include "magcal/storage.hpp"

namespace magcal::api {

// What an upload handler is asked to do about the key (both null: no key, a plain upload).
struct KeyedUpload {
  const storage::IdempotencyKey* store = nullptr;  // store this key with the batches
  // The batches a lost answer's upload stored: answer for them, store nothing.
  const std::vector<storage::BatchRef>* already_stored = nullptr;
};

// Runs `upload` under the request's Idempotency-Key, as described above.
//   takes    the context, the request, the key's scope and the handler (which passes the
//            KeyedUpload to run_upload through Upload);
//   returns  the handler's reply, a replay, or the 400/409/422 problem; never throws more than
//            the handler does.
Reply with_idempotency(ServiceContext& context, const ApiRequest& request, std::string scope,
                       const std::function<Reply(const KeyedUpload&)>& upload);

}  // namespace magcal::api
