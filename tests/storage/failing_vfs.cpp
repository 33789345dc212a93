// failing_vfs.cpp — the forwarding VFS and the connection spy (see failing_vfs.hpp).
//
// Layout of one open file: SQLite allocates szOsFile bytes per file; the shim's ShimFile comes
// first (its sqlite3_file header points at the shim's io methods), the real VFS's file object
// right after it. Every io method unwraps to the real file and calls the real method, except that
// xWrite / xSync consult the fault switches first.
#include "failing_vfs.hpp"

#include <array>
#include <atomic>
#include <cassert>
#include <mutex>
#include <set>

namespace magcal::storage::testing {
namespace {

constexpr int kKinds = 3;

struct State {
  std::atomic<int> fail_write[kKinds] = {};
  std::atomic<int> fail_sync[kKinds] = {};
  std::atomic<uint64_t> writes[kKinds] = {};
  std::atomic<uint64_t> syncs[kKinds] = {};
  std::atomic<uint64_t> failed{0};
};
State& state() {
  static State s;
  return s;
}

sqlite3_vfs* g_real = nullptr;
sqlite3_vfs g_shim{};
std::mutex g_install_mutex;

struct ShimFile {
  sqlite3_file base;
  FileKind kind;
  sqlite3_file* real;
};
static_assert(sizeof(ShimFile) % 8 == 0, "the real file object that follows must stay aligned");

int index(FileKind kind) { return static_cast<int>(kind); }
sqlite3_file* real_of(sqlite3_file* f) { return reinterpret_cast<ShimFile*>(f)->real; }
FileKind kind_of(sqlite3_file* f) { return reinterpret_cast<ShimFile*>(f)->kind; }

// ---- io methods: forward, with the two fault points ----
int shim_close(sqlite3_file* f) { return real_of(f)->pMethods->xClose(real_of(f)); }
int shim_read(sqlite3_file* f, void* buf, int n, sqlite3_int64 off) {
  return real_of(f)->pMethods->xRead(real_of(f), buf, n, off);
}
int shim_write(sqlite3_file* f, const void* buf, int n, sqlite3_int64 off) {
  State& s = state();
  const int i = index(kind_of(f));
  if (const int rc = s.fail_write[i].load()) {
    ++s.failed;
    return rc;
  }
  ++s.writes[i];
  return real_of(f)->pMethods->xWrite(real_of(f), buf, n, off);
}
int shim_truncate(sqlite3_file* f, sqlite3_int64 size) {
  return real_of(f)->pMethods->xTruncate(real_of(f), size);
}
int shim_sync(sqlite3_file* f, int flags) {
  State& s = state();
  const int i = index(kind_of(f));
  if (const int rc = s.fail_sync[i].load()) {
    ++s.failed;
    return rc;
  }
  ++s.syncs[i];
  return real_of(f)->pMethods->xSync(real_of(f), flags);
}
int shim_file_size(sqlite3_file* f, sqlite3_int64* size) {
  return real_of(f)->pMethods->xFileSize(real_of(f), size);
}
int shim_lock(sqlite3_file* f, int level) { return real_of(f)->pMethods->xLock(real_of(f), level); }
int shim_unlock(sqlite3_file* f, int level) {
  return real_of(f)->pMethods->xUnlock(real_of(f), level);
}
int shim_check_reserved(sqlite3_file* f, int* out) {
  return real_of(f)->pMethods->xCheckReservedLock(real_of(f), out);
}
int shim_file_control(sqlite3_file* f, int op, void* arg) {
  return real_of(f)->pMethods->xFileControl(real_of(f), op, arg);
}
int shim_sector_size(sqlite3_file* f) { return real_of(f)->pMethods->xSectorSize(real_of(f)); }
int shim_device_characteristics(sqlite3_file* f) {
  return real_of(f)->pMethods->xDeviceCharacteristics(real_of(f));
}
int shim_shm_map(sqlite3_file* f, int region, int size, int extend, void volatile** out) {
  return real_of(f)->pMethods->xShmMap(real_of(f), region, size, extend, out);
}
int shim_shm_lock(sqlite3_file* f, int offset, int n, int flags) {
  return real_of(f)->pMethods->xShmLock(real_of(f), offset, n, flags);
}
void shim_shm_barrier(sqlite3_file* f) { real_of(f)->pMethods->xShmBarrier(real_of(f)); }
int shim_shm_unmap(sqlite3_file* f, int delete_flag) {
  return real_of(f)->pMethods->xShmUnmap(real_of(f), delete_flag);
}
int shim_fetch(sqlite3_file* f, sqlite3_int64 off, int amount, void** out) {
  return real_of(f)->pMethods->xFetch(real_of(f), off, amount, out);
}
int shim_unfetch(sqlite3_file* f, sqlite3_int64 off, void* p) {
  return real_of(f)->pMethods->xUnfetch(real_of(f), off, p);
}

const sqlite3_io_methods kShimMethods = {
    3,
    shim_close,
    shim_read,
    shim_write,
    shim_truncate,
    shim_sync,
    shim_file_size,
    shim_lock,
    shim_unlock,
    shim_check_reserved,
    shim_file_control,
    shim_sector_size,
    shim_device_characteristics,
    shim_shm_map,
    shim_shm_lock,
    shim_shm_barrier,
    shim_shm_unmap,
    shim_fetch,
    shim_unfetch,
};

// ---- vfs methods: xOpen wraps, the rest forward to the real VFS ----
int shim_open(sqlite3_vfs*, sqlite3_filename name, sqlite3_file* file, int flags, int* out_flags) {
  ShimFile* shim = reinterpret_cast<ShimFile*>(file);
  shim->kind = (flags & SQLITE_OPEN_MAIN_DB) ? FileKind::main_db
               : (flags & SQLITE_OPEN_WAL)   ? FileKind::wal
                                             : FileKind::other;
  shim->real = reinterpret_cast<sqlite3_file*>(shim + 1);
  shim->real->pMethods = nullptr;
  const int rc = g_real->xOpen(g_real, name, shim->real, flags, out_flags);
  // SQLite calls xClose whenever pMethods is set, even after a failed xOpen: mirror the real one.
  if (shim->real->pMethods != nullptr) {
    assert(shim->real->pMethods->iVersion >= 3);  // unix: xShm* and xFetch present
    shim->base.pMethods = &kShimMethods;
  } else {
    shim->base.pMethods = nullptr;
  }
  return rc;
}
int shim_delete(sqlite3_vfs*, const char* name, int sync_dir) {
  return g_real->xDelete(g_real, name, sync_dir);
}
int shim_access(sqlite3_vfs*, const char* name, int flags, int* out) {
  return g_real->xAccess(g_real, name, flags, out);
}
int shim_full_pathname(sqlite3_vfs*, const char* name, int n, char* out) {
  return g_real->xFullPathname(g_real, name, n, out);
}
void* shim_dl_open(sqlite3_vfs*, const char* name) { return g_real->xDlOpen(g_real, name); }
void shim_dl_error(sqlite3_vfs*, int n, char* out) { g_real->xDlError(g_real, n, out); }
void (*shim_dl_sym(sqlite3_vfs*, void* handle, const char* symbol))(void) {
  return g_real->xDlSym(g_real, handle, symbol);
}
void shim_dl_close(sqlite3_vfs*, void* handle) { g_real->xDlClose(g_real, handle); }
int shim_randomness(sqlite3_vfs*, int n, char* out) { return g_real->xRandomness(g_real, n, out); }
int shim_sleep(sqlite3_vfs*, int us) { return g_real->xSleep(g_real, us); }
int shim_current_time(sqlite3_vfs*, double* out) { return g_real->xCurrentTime(g_real, out); }
int shim_get_last_error(sqlite3_vfs*, int n, char* out) {
  return g_real->xGetLastError ? g_real->xGetLastError(g_real, n, out) : 0;
}
int shim_current_time_int64(sqlite3_vfs*, sqlite3_int64* out) {
  return g_real->xCurrentTimeInt64(g_real, out);
}
int shim_set_system_call(sqlite3_vfs*, const char* name, sqlite3_syscall_ptr call) {
  return g_real->xSetSystemCall(g_real, name, call);
}
sqlite3_syscall_ptr shim_get_system_call(sqlite3_vfs*, const char* name) {
  return g_real->xGetSystemCall(g_real, name);
}
const char* shim_next_system_call(sqlite3_vfs*, const char* name) {
  return g_real->xNextSystemCall(g_real, name);
}

// ---- connection spy ----
std::mutex g_spy_mutex;
std::set<sqlite3*>& spied() {
  static std::set<sqlite3*> s;
  return s;
}
bool g_spy_installed = false;

int on_close(unsigned type, void*, void* db, void*) {
  if (type == SQLITE_TRACE_CLOSE) {
    std::lock_guard lock(g_spy_mutex);
    spied().erase(static_cast<sqlite3*>(db));
  }
  return 0;
}

// An auto-extension runs inside every sqlite3_open_v2 of the process, on the opening thread.
int on_open(sqlite3* db, const char**, const sqlite3_api_routines*) {
  std::lock_guard lock(g_spy_mutex);
  spied().insert(db);
  sqlite3_trace_v2(db, SQLITE_TRACE_CLOSE, on_close, nullptr);
  return SQLITE_OK;
}
using AutoExtension = void (*)(void);
AutoExtension auto_extension() { return reinterpret_cast<AutoExtension>(&on_open); }

}  // namespace

void FailingVfs::install() {
  std::lock_guard lock(g_install_mutex);
  if (g_real != nullptr) return;
  g_real = sqlite3_vfs_find(nullptr);
  assert(g_real != nullptr);
  g_shim = sqlite3_vfs{};
  g_shim.iVersion = 3;
  g_shim.szOsFile = static_cast<int>(sizeof(ShimFile)) + g_real->szOsFile;
  g_shim.mxPathname = g_real->mxPathname;
  g_shim.zName = "magcal-failing-vfs";
  g_shim.xOpen = shim_open;
  g_shim.xDelete = shim_delete;
  g_shim.xAccess = shim_access;
  g_shim.xFullPathname = shim_full_pathname;
  g_shim.xDlOpen = shim_dl_open;
  g_shim.xDlError = shim_dl_error;
  g_shim.xDlSym = shim_dl_sym;
  g_shim.xDlClose = shim_dl_close;
  g_shim.xRandomness = shim_randomness;
  g_shim.xSleep = shim_sleep;
  g_shim.xCurrentTime = shim_current_time;
  g_shim.xGetLastError = shim_get_last_error;
  g_shim.xCurrentTimeInt64 = shim_current_time_int64;
  g_shim.xSetSystemCall = shim_set_system_call;
  g_shim.xGetSystemCall = shim_get_system_call;
  g_shim.xNextSystemCall = shim_next_system_call;
  clear();
  State& s = state();
  for (int k = 0; k < kKinds; ++k) s.writes[k] = s.syncs[k] = 0;
  s.failed = 0;
  sqlite3_vfs_register(&g_shim, /*makeDflt=*/1);
}

void FailingVfs::uninstall() {
  std::lock_guard lock(g_install_mutex);
  if (g_real == nullptr) return;
  clear();
  sqlite3_vfs_unregister(&g_shim);
  sqlite3_vfs_register(g_real, /*makeDflt=*/1);
  g_real = nullptr;
}

void FailingVfs::fail_writes(FileKind kind, int sqlite_rc) {
  state().fail_write[index(kind)] = sqlite_rc;
}
void FailingVfs::fail_syncs(FileKind kind, int sqlite_rc) {
  state().fail_sync[index(kind)] = sqlite_rc;
}
void FailingVfs::clear() {
  for (int k = 0; k < kKinds; ++k) {
    state().fail_write[k] = 0;
    state().fail_sync[k] = 0;
  }
}
uint64_t FailingVfs::syncs(FileKind kind) { return state().syncs[index(kind)].load(); }
uint64_t FailingVfs::writes(FileKind kind) { return state().writes[index(kind)].load(); }
uint64_t FailingVfs::failed_calls() { return state().failed.load(); }

void ConnectionSpy::install() {
  std::lock_guard lock(g_spy_mutex);
  if (g_spy_installed) return;
  spied().clear();
  sqlite3_auto_extension(auto_extension());
  g_spy_installed = true;
}

void ConnectionSpy::uninstall() {
  std::lock_guard lock(g_spy_mutex);
  if (!g_spy_installed) return;
  sqlite3_cancel_auto_extension(auto_extension());
  for (sqlite3* db : spied()) sqlite3_trace_v2(db, 0, nullptr, nullptr);
  spied().clear();
  g_spy_installed = false;
}

std::vector<sqlite3*> ConnectionSpy::live() {
  std::lock_guard lock(g_spy_mutex);
  return {spied().begin(), spied().end()};
}

std::string ConnectionSpy::query(sqlite3* db, const char* sql) {
  sqlite3_stmt* statement = nullptr;
  std::string out;
  if (sqlite3_prepare_v2(db, sql, -1, &statement, nullptr) == SQLITE_OK &&
      sqlite3_step(statement) == SQLITE_ROW) {
    const unsigned char* text = sqlite3_column_text(statement, 0);
    out = text ? reinterpret_cast<const char*>(text) : "";
  }
  sqlite3_finalize(statement);
  return out;
}

}  // namespace magcal::storage::testing
