// pg_listener.cpp — see pg_listener.hpp.
#include "pg/pg_listener.hpp"

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>

#include "pg/pg_pool.hpp"

namespace magcal::storage::detail {
namespace {

constexpr std::string_view kDevicePrefix = "device:";
constexpr std::string_view kSuitPrefix = "suit:";

Change change_from_payload(std::string_view payload) {
  if (payload.starts_with(kDevicePrefix)) {
    return {Change::Kind::device, std::string(payload.substr(kDevicePrefix.size())), true};
  }
  if (payload.starts_with(kSuitPrefix)) {
    return {Change::Kind::suit, std::string(payload.substr(kSuitPrefix.size())), true};
  }
  // A payload this version does not know (a newer replica): assume the worst, flush everything.
  return {Change::Kind::everything, {}, true};
}

}  // namespace

PgListener::PgListener(std::string conninfo, ChangeAnnouncer& announcer,
                       std::function<void()> on_lost)
    : conninfo_(std::move(conninfo)), announcer_(announcer), on_lost_(std::move(on_lost)) {
  if (pipe2(wake_pipe_, O_CLOEXEC | O_NONBLOCK) != 0) wake_pipe_[0] = wake_pipe_[1] = -1;
  announcer_.set_live(connect_and_listen());
  thread_ = std::thread([this] { run(); });
}

PgListener::~PgListener() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  stop_requested_.notify_all();
  if (wake_pipe_[1] >= 0) {
    const char byte = 1;
    [[maybe_unused]] const ssize_t written = write(wake_pipe_[1], &byte, 1);
  }
  if (thread_.joinable()) thread_.join();
  connection_.reset();
  for (int fd : wake_pipe_) {
    if (fd >= 0) close(fd);
  }
}

bool PgListener::connect_and_listen() {
  Result<std::unique_ptr<PgConnection>> made = PgConnection::connect(conninfo_, 0);
  if (!made.ok()) return false;
  PgConnection& connection = **made.value;
  Result<PgResult> schema =
      connection.query("SELECT 'magcald.' || current_schema()", {}, "current schema");
  if (!schema.ok() || PQntuples(schema.value->get()) != 1) return false;
  const std::string channel = PgRow(schema.value->get(), 0).text(0);
  char* quoted = PQescapeIdentifier(connection.handle(), channel.data(), channel.size());
  if (quoted == nullptr) return false;
  const std::string listen = std::string("LISTEN ") + quoted;
  PQfreemem(quoted);
  if (!connection.exec(listen.c_str(), "listen").ok()) return false;
  connection_ = std::move(*made.value);
  return true;
}

void PgListener::run() {
  std::chrono::milliseconds backoff = PgPool::kMinBackoff;
  for (;;) {
    if (connection_ == nullptr) {
      {
        std::unique_lock lock(mutex_);
        if (stop_requested_.wait_for(lock, backoff, [this] { return stopping_; })) return;
      }
      if (!connect_and_listen()) {
        backoff = std::min(backoff * 2, PgPool::kMaxBackoff);
        continue;
      }
      backoff = PgPool::kMinBackoff;
      ++reconnects_;
      announcer_.set_live(true);
    }
    if (!wait_for_input()) return;
    deliver_notifications();
  }
}

bool PgListener::wait_for_input() {
  pollfd fds[2] = {{PQsocket(connection_->handle()), POLLIN, 0}, {wake_pipe_[0], POLLIN, 0}};
  const int ready = poll(fds, wake_pipe_[0] >= 0 ? 2 : 1, -1);
  const bool failed = ready < 0 && errno != EINTR;
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return false;
  }
  if (failed) lose_connection();
  return true;
}

void PgListener::deliver_notifications() {
  if (connection_ == nullptr) return;
  if (PQconsumeInput(connection_->handle()) == 0 || connection_->broken()) {
    lose_connection();
    return;
  }
  while (PGnotify* notification = PQnotifies(connection_->handle())) {
    announcer_.announce(change_from_payload(notification->extra));
    PQfreemem(notification);
  }
}

void PgListener::lose_connection() {
  connection_.reset();
  announcer_.set_live(false);
  on_lost_();
}

}  // namespace magcal::storage::detail
