// failing_vfs.hpp — I/O faults on demand, without privileges: an SQLite VFS that forwards every
// call to the default VFS ("unix") and, when told to, fails the writes or the syncs of one kind of
// file (the main database, its WAL, or anything else) with a chosen SQLite error code.
//
// Why a VFS. The rule under test is "nothing is acknowledged before a durable commit": a COMMIT
// whose WAL cannot be written or fsynced must fail the requests it carries. A real full disk needs
// a small tmpfs (CAP_SYS_ADMIN) and a real fsync failure needs a failing device; a VFS shim is
// SQLite's own documented seam for both, works for any user, and keeps SQLite real (every call that
// is not failed goes to the real unix VFS and the real file). It is installed as the *default* VFS,
// so magcal's storage opens its connections through it without any change or test hook.
//
// Counters (per kind of file, since install()) let tests see the I/O itself: with
// synchronous=FULL in WAL mode every COMMIT syncs the WAL before it returns; with NORMAL or OFF it
// does not.
//
// Also here: ConnectionSpy, which records every connection the process opens (an SQLite
// auto-extension) and forgets it when it closes (SQLITE_TRACE_CLOSE), so a test can ask each live
// connection for its pragmas — e.g. the writer's `PRAGMA synchronous`.
//
// Thread-safety: the switches and counters are atomics (SQLite calls the VFS from the writer,
// reader and checkpointer threads); install/uninstall must not race with opening connections.
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <vector>

namespace magcal::storage::testing {

enum class FileKind { main_db, wal, other };

class FailingVfs {
 public:
  // Registers the shim as SQLite's default VFS (forwarding to the current default). Connections
  // opened from now on use it. Idempotent.
  static void install();
  // Restores the previous default. Every connection opened through the shim must be closed.
  static void uninstall();

  // From now on every xWrite (xSync) on files of `kind` returns `sqlite_rc` without touching the
  // file, until clear(). sqlite_rc e.g. SQLITE_FULL (disk full), SQLITE_IOERR_FSYNC.
  static void fail_writes(FileKind kind, int sqlite_rc);
  static void fail_syncs(FileKind kind, int sqlite_rc);
  static void clear();

  // Calls that reached the real file (failed ones not included), and the ones failed on purpose.
  static uint64_t syncs(FileKind kind);
  static uint64_t writes(FileKind kind);
  static uint64_t failed_calls();
};

// Every live connection of the process (see the header comment).
class ConnectionSpy {
 public:
  static void install();
  static void uninstall();
  static std::vector<sqlite3*> live();
  // Runs a single-value pragma/query on `db` and returns its first column as text ("" on error).
  // Only call it for a connection no other thread is using at that moment.
  static std::string query(sqlite3* db, const char* sql);
};

}  // namespace magcal::storage::testing
