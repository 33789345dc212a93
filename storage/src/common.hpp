// common.hpp — the rules both backends apply the same way (internal): argument checks, limits,
// result helpers, the "nearest" choice, history page trimming and change announcements.
//
// Anything that decides what a call accepts or answers, independent of how the rows are stored,
// lives here once, so the SQLite and PostgreSQL backends cannot drift apart.
#pragma once

#include <cstdint>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/storage.hpp"

namespace magcal::storage::detail {

// history() page size bounds (the API documents limit 1..1000).
inline constexpr int kMinPageLimit = 1;
inline constexpr int kMaxPageLimit = 1000;
// Longest id storage accepts. The API allows 64 characters; this only stops pathological input
// reaching the database if a caller forgets to validate.
inline constexpr size_t kMaxIdLength = 256;
inline constexpr int64_t kEarliest = std::numeric_limits<int64_t>::min();
inline constexpr int64_t kLatest = std::numeric_limits<int64_t>::max();

// What backup_file / backup_to answer for a PostgreSQL database.
inline constexpr std::string_view kUsePgDump =
    "magcald backup copies SQLite files only; back up a PostgreSQL database with pg_dump (or the "
    "server's own replication / point-in-time recovery)";

int64_t now_us();

inline Status invalid(std::string message) { return {StatusCode::invalid, std::move(message)}; }
inline Status not_found(std::string message) { return {StatusCode::not_found, std::move(message)}; }

template <class T>
Result<T> failure(Status status) {
  return {std::move(status), std::nullopt};
}
template <class T>
Result<T> success(T value) {
  return {{}, std::move(value)};
}

// invalid for an empty or overlong id.
Status check_id(std::string_view what, const std::string& id);
// invalid for an empty device id or a non-finite temperature.
Status check_new_batch(const NewBatch& batch);
// insert_batches' argument rules: non-empty, as many calibrations as batches, each batch valid.
Status check_new_batches(const std::vector<NewBatch>& batches,
                         const std::vector<NewCalibration>& calibrations);
// After insert_batches stored `batches` (with `created_at_us`) as `refs`, each ref's current
// says what its own insert found; a later batch of the same call for the same device that is
// accepted and sorts after an earlier one (its id is larger) replaced that one: clears it.
void replaced_within_call(const std::vector<NewBatch>& batches,
                          const std::vector<NewCalibration>& calibrations, int64_t created_at_us,
                          std::vector<BatchRef>& refs);
// invalid for an empty suit id, an empty member id or a device listed twice.
Status check_suit(const Suit& suit);
// history()'s limit and cursor; on success `position` is where the page starts (exclusive).
Status check_history_request(int limit, const std::optional<std::string>& cursor,
                             int64_t& position_recorded_at_us, int64_t& position_batch_id);
// devices()'s limit and cursor; on success `after` is the last device id of the previous page
// ("" for the first page: every id sorts after it).
Status check_device_page_request(int limit, const std::optional<std::string>& cursor,
                                 std::string& after);
// As finish_history_page, for a page of devices.
void finish_device_page(DevicePage& page, int limit);

// accepted_between()'s window rules (since ≤ until, last_n ≥ 1).
Status check_window(int64_t since_us, int64_t until_us, std::optional<int> last_n);

// invalid for an empty or overlong scope, key or fingerprint.
Status check_idempotency_key(const IdempotencyKey& key);
// Batch ids as stored with an idempotency key: "[12,13]"; and back (nullopt for anything else).
std::string encode_batch_ids(const std::vector<BatchRef>& refs);
std::optional<std::vector<int64_t>> decode_batch_ids(std::string_view text);
// The conflict an insert gets for a key its scope already holds.
Status idempotency_key_taken(const IdempotencyKey& key);

// Backends fetch limit + 1 rows: the extra row only says that a next page exists. Trims the
// page to `limit` and sets next_cursor from its last item.
void finish_history_page(Page& page, int limit);

// TimePolicy::nearest from the closest accepted calibration on each side of `at_us`: the closer
// one; on an exact tie of distances, before (the one that was in force).
std::optional<CalibrationRow> pick_nearest(std::optional<CalibrationRow> before,
                                           std::optional<CalibrationRow> after, int64_t at_us);

// Holds the change listener and calls it (see Database::set_change_listener), and whether
// changes are being announced at all right now (`live`; always true for SQLite).
class ChangeAnnouncer {
 public:
  // Replaces the listener and tells it at once whether changes are announced now.
  void set(ChangeListener listener);
  // Records whether changes are announced from now on and tells the listener with an
  // `everything` change (which also flushes whatever it cached).
  void set_live(bool live);
  void announce(const Change& change);
  void devices(const std::vector<NewBatch>& batches);
  void device(const std::string& device_id);
  void suit(const std::string& suit_id);

 private:
  // Held while the listener runs: once set() has returned, the old one is never called again.
  // Also orders set_live() against set(): a new listener always learns the latest state.
  std::mutex mutex_;
  ChangeListener listener_;
  bool live_ = true;
};

}  // namespace magcal::storage::detail
