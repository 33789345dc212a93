// process_lock.cpp — see process_lock.hpp.
#include "process_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace magcal::storage::detail {
namespace {

// Longest pid text we read back from a lock file ("4194304\n" is the largest Linux pid).
constexpr size_t kPidTextMax = 32;

std::string holder_of(int fd) {
  char text[kPidTextMax] = {};
  const ssize_t got = pread(fd, text, sizeof text - 1, 0);
  if (got <= 0) return "unknown pid";
  std::string pid(text, static_cast<size_t>(got));
  while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
  return pid.empty() ? "unknown pid" : "pid " + pid;
}

void write_own_pid(int fd) {
  const std::string pid = std::to_string(getpid()) + "\n";
  // Best effort: the pid only makes the refusal message more helpful.
  [[maybe_unused]] const bool written =
      ftruncate(fd, 0) == 0 && pwrite(fd, pid.data(), pid.size(), 0) > 0;
}

}  // namespace

std::string ProcessLock::lock_path(const std::string& database_path) {
  return database_path + ".lock";
}

Result<ProcessLock> ProcessLock::acquire(const std::string& database_path) {
  const std::string path = lock_path(database_path);
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int error_number = errno;
    const bool refused = error_number == EACCES || error_number == EROFS || error_number == EPERM ||
                         error_number == ENOSPC;
    return {{refused ? StatusCode::read_only : StatusCode::io_error,
             "cannot create lock file " + path + ": " + std::strerror(error_number)},
            std::nullopt};
  }
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int error_number = errno;
    const std::string holder = error_number == EWOULDBLOCK ? holder_of(fd) : std::string();
    ::close(fd);
    if (error_number == EWOULDBLOCK) {
      return {{StatusCode::busy, "database " + database_path +
                                     " is in use by another magcald process (" + holder +
                                     ", lock " + path +
                                     "); one SQLite file serves one process — use PostgreSQL "
                                     "for several replicas"},
              std::nullopt};
    }
    return {{StatusCode::io_error, "cannot lock " + path + ": " + std::strerror(error_number)},
            std::nullopt};
  }
  write_own_pid(fd);
  return {{}, ProcessLock(fd)};
}

ProcessLock::ProcessLock(ProcessLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }

ProcessLock& ProcessLock::operator=(ProcessLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

ProcessLock::~ProcessLock() {
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace magcal::storage::detail
