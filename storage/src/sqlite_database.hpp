// sqlite_database.hpp — the SQLite backend of magcal::storage::Database (internal).
//
// One process, one file: a ProcessLock next to the database is held for the object's life, so a
// second magcald on the same file refuses to start instead of serving answers its cache never
// hears are stale. Writes go through the single Writer thread (group commit), reads through the
// ReaderPool; see writer.hpp, reader_pool.hpp, checkpointer.hpp, schema.hpp.
#pragma once

#include <memory>
#include <string>

#include "common.hpp"
#include "magcal/storage.hpp"
#include "process_lock.hpp"
#include "reader_pool.hpp"
#include "writer.hpp"

namespace magcal::storage::detail {

class SqliteDatabase final : public Database {
 public:
  // Database::open for a file path (see storage.hpp for the whole contract).
  static Result<std::unique_ptr<Database>> open(const OpenOptions& options);
  ~SqliteDatabase() override;

  Result<BatchRef> insert_batch(const NewBatch& batch, const NewCalibration& calibration) override;
  Result<std::vector<BatchRef>> insert_batches(const std::vector<NewBatch>& batches,
                                               const std::vector<NewCalibration>& calibrations,
                                               const IdempotencyKey* key) override;
  Result<IdempotencyRecord> idempotency_record(const std::string& scope,
                                               const std::string& key) override;
  Status store_idempotent_response(const std::string& scope, const std::string& key,
                                   const StoredResponse& response) override;
  Result<int64_t> sweep_idempotency_keys(int max_rows) override;
  Result<CalibrationRow> current_calibration(const std::string& device_id,
                                             std::optional<int64_t> at_us,
                                             TimePolicy policy) override;
  Result<Page> history(const std::string& device_id, int limit,
                       const std::optional<std::string>& cursor) override;
  Result<std::vector<WindowEntry>> accepted_between(const std::string& device_id,
                                                    std::optional<int64_t> since_us,
                                                    std::optional<int64_t> until_us,
                                                    std::optional<int> last_n,
                                                    const KnownBatch& known) override;
  Result<BatchSamples> batch_samples(const std::string& device_id, int64_t batch_id) override;
  Result<DevicePage> devices(int limit, const std::optional<std::string>& cursor) override;
  Result<bool> device_exists(const std::string& device_id) override;
  Result<Suit> put_suit(const Suit& suit) override;
  Result<Suit> get_suit(const std::string& suit_id) override;
  Result<bool> delete_suit(const std::string& suit_id) override;
  Result<std::vector<Suit>> suits() override;
  Status ping() override;
  Status backup_to(const std::string& out_path) override;
  Status check_writable() override;
  Status verify() override;
  StorageStats stats() const override;
  void set_change_listener(ChangeListener listener) override;

 private:
  SqliteDatabase(const OpenOptions& options, std::string folder, ProcessLock lock);

  OpenOptions options_;
  std::string folder_;
  ProcessLock lock_;
  ReaderPool readers_;
  std::unique_ptr<Writer> writer_;
  ChangeAnnouncer changes_;
};

}  // namespace magcal::storage::detail
