// group_commit.hpp — the queue, the writer thread and the acknowledgement rule that the SQLite
// and the PostgreSQL writers share (internal).
//
// Both backends commit writes in groups: submit() queues a request and blocks its caller; one
// writer thread repeatedly takes every queued request (at most max_group, never waiting for more:
// a lone request commits at once, and requests arriving during a commit form the next group) and
// hands the group to the backend's run_group, which runs it in one transaction and then calls
// complete(). complete() is the one place where callers are answered, and it enforces the rule
// that matters: if the transaction as a whole failed, every request in it gets that failure —
// including the ones whose own work had succeeded — so nothing is acknowledged without its
// COMMIT. It also keeps the write counters that StorageStats reports.
//
// Invariants: every submitted request is completed exactly once (complete() or the shutting_down
// refusal in submit()); after stop() returns, no request is queued and the thread has exited.
#pragma once

#include <algorithm>
#include <atomic>
#include <cassert>
#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

#include "magcal/storage.hpp"

namespace magcal::storage::detail {

// Request: the backend's queued unit of work; it must have a member `std::promise<Status> done`.
template <class Request>
class GroupCommit {
 public:
  using RunGroup = std::function<void(const std::vector<Request*>&)>;

  explicit GroupCommit(int max_group) : max_group_(static_cast<size_t>(std::max(1, max_group))) {}
  ~GroupCommit() { stop(); }
  GroupCommit(const GroupCommit&) = delete;
  GroupCommit& operator=(const GroupCommit&) = delete;

  // Starts the writer thread, which passes each group to run_group. run_group must call
  // complete() for the group before it returns. Call once, after the backend is ready to write.
  void start(RunGroup run_group) {
    thread_ = std::thread([this, run = std::move(run_group)] {
      for (std::vector<Request*> group = take_group(); !group.empty(); group = take_group())
        run(group);
    });
  }

  // Queues `request` and blocks until its group's transaction has ended.
  //   returns: the request's status as complete() set it; shutting_down after stop().
  Status submit(Request& request) {
    std::future<Status> done = request.done.get_future();
    {
      std::lock_guard lock(mutex_);
      if (stopping_) return {StatusCode::shutting_down, "database is shutting down"};
      queue_.push_back(&request);
    }
    wake_.notify_one();
    return done.get();
  }

  // Refuses new requests, lets the thread complete everything already queued, joins it.
  void stop() {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_one();
    if (thread_.joinable()) thread_.join();
  }

  // Answers every request of `group`. Takes each request's own status (results, parallel to
  // group) and the status of the transaction that carried them (ok: committed, or rolled back
  // because no request succeeded). A failed transaction overrides every successful result.
  void complete(const std::vector<Request*>& group, std::vector<Status> results,
                const Status& transaction) {
    assert(results.size() == group.size());
    requests_ += group.size();
    if (!transaction.ok()) {
      ++transactions_failed_;
      for (Status& result : results) {
        if (result.ok()) result = transaction;  // lost with the transaction
      }
    } else if (std::any_of(results.begin(), results.end(),
                           [](const Status& s) { return s.ok(); })) {
      ++transactions_;
      uint64_t seen = max_group_seen_.load();
      while (group.size() > seen && !max_group_seen_.compare_exchange_weak(seen, group.size())) {}
    }
    for (size_t i = 0; i < group.size(); ++i) {
      if (!results[i].ok()) ++requests_failed_;
      group[i]->done.set_value(std::move(results[i]));
    }
  }

  // Every request of `group` gets `failure` (a transaction that could not even begin).
  void fail(const std::vector<Request*>& group, const Status& failure) {
    assert(!failure.ok());
    complete(group, std::vector<Status>(group.size()), failure);
  }

  void add_stats(StorageStats& stats) const {
    stats.write_requests += requests_.load();
    stats.write_requests_failed += requests_failed_.load();
    stats.transactions += transactions_.load();
    stats.transactions_failed += transactions_failed_.load();
    stats.max_group_size = std::max<uint64_t>(stats.max_group_size, max_group_seen_.load());
  }

 private:
  // Blocks until there is work or stop(); returns up to max_group requests, empty once stopping
  // and drained.
  std::vector<Request*> take_group() {
    std::unique_lock lock(mutex_);
    wake_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
    std::vector<Request*> group;
    while (!queue_.empty() && group.size() < max_group_) {
      group.push_back(queue_.front());
      queue_.pop_front();
    }
    return group;
  }

  const size_t max_group_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Request*> queue_;
  bool stopping_ = false;
  std::thread thread_;

  std::atomic<uint64_t> requests_{0};
  std::atomic<uint64_t> requests_failed_{0};
  std::atomic<uint64_t> transactions_{0};
  std::atomic<uint64_t> transactions_failed_{0};
  std::atomic<uint64_t> max_group_seen_{0};
};

}  // namespace magcal::storage::detail
