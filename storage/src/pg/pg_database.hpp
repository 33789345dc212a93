// pg_database.hpp — the PostgreSQL backend of magcal::storage::Database (internal).
//
// Stateless replicas: any number of magcald processes open the same database. Reads run on a
// pooled connection (pg_pool.hpp); writes go through the PgWriter (group commit, pg_writer.hpp)
// on a connection of its own (kWriterConnections), each NOTIFYing its change in the same
// transaction (pg_statements.cpp), and a PgListener hears every process's changes and announces
// them to the change listener. The schema is checked (and migrated once, under an advisory lock) on
// every new connection, so a replica started before the server — or before another replica migrated
// — and one that outlived a server restart all end up checked without being restarted.
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "common.hpp"
#include "magcal/storage.hpp"
#include "pg/pg_connection.hpp"
#include "pg/pg_listener.hpp"
#include "pg/pg_pool.hpp"
#include "pg/pg_writer.hpp"

namespace magcal::storage::detail {

class PgDatabase final : public Database {
 public:
  // Database::open for a PostgreSQL URI (see storage.hpp for the whole contract).
  static Result<std::unique_ptr<Database>> open(const OpenOptions& options);
  ~PgDatabase() override;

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
  explicit PgDatabase(const OpenOptions& options);
  // One batch as one request of the writer, pipelined with its group when the group allows;
  // `failure_prefix` goes before the message of the batch's own failure.
  Status submit_one_batch(const NewBatch& batch, const NewCalibration& calibration,
                          int64_t created_at_us, BatchRef& ref, std::string_view failure_prefix);
  template <class Fn>
  Status read(Fn&& fn) {
    return pool_.with_connection(fn, /*retry_once=*/true);
  }

  // The writer's own pool: one connection, since the writer runs one group at a time. Kept apart
  // from the readers' so that the pages every upload appends (the samples' TOAST chunks above
  // all) are written by one server backend: a backend's first touch of a shared-buffer page costs
  // it a page fault, so spreading the writes over the read pool multiplied those faults by its
  // size (measured on the 2-core dev VM: 60 faults and 7 ms of server CPU per upload with 16
  // pooled connections, 15–25 faults and 4–5 ms with 4).
  static constexpr int kWriterConnections = 1;

  ChangeAnnouncer changes_;
  PgPool pool_;        // reads
  PgPool write_pool_;  // the writer's
  std::unique_ptr<PgListener> listener_;
  std::unique_ptr<PgWriter> writer_;
};

}  // namespace magcal::storage::detail
