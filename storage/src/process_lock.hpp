// process_lock.hpp — one magcald process per SQLite file (internal).
//
// A SQLite file shared by two magcald processes would be written correctly (SQLite locks), but
// each process caches rendered calibrations and only hears of its own writes: the other one would
// keep answering with — and 304-confirming — a calibration that was replaced. So the SQLite
// backend holds an exclusive flock(2) on "<database>.lock" for as long as the database is open,
// and a second open is refused with busy, naming the pid written into the lock file.
//
// flock, not fcntl: SQLite's own locks are POSIX (fcntl) locks, which are independent of flock
// locks on Linux, and are dropped when any descriptor of the file is closed; a separate lock file
// with flock can interfere with neither. The lock dies with the process (also on SIGKILL), so a
// crash never leaves the file locked. `magcald backup` reads the database without the lock.
#pragma once

#include <optional>
#include <string>

#include "magcal/storage.hpp"

namespace magcal::storage::detail {

class ProcessLock {
 public:
  // Takes the lock for `database_path` (creating "<database_path>.lock" if missing).
  //   returns:  the held lock
  //   can fail: busy (another process — or another open in this one — holds it; the message
  //             names the holder's pid); read_only / io_error (the lock file cannot be created)
  static Result<ProcessLock> acquire(const std::string& database_path);

  ProcessLock(ProcessLock&& other) noexcept;
  ProcessLock& operator=(ProcessLock&& other) noexcept;
  ProcessLock(const ProcessLock&) = delete;
  ProcessLock& operator=(const ProcessLock&) = delete;
  ~ProcessLock();  // releases the lock (the file stays: removing it would race a new holder)

  static std::string lock_path(const std::string& database_path);

 private:
  explicit ProcessLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

}  // namespace magcal::storage::detail
