// The database or its folder becoming read-only: uploads get read_only (never a crash, never a
// false acknowledgement), reads keep working, and writes recover once it is writable again.
//
// How the file is made read-only, for real:
//   - not root: chmod a-w on the file and the folder (the kernel then refuses write opens);
//   - root (CI and these machines): chmod does not stop root, so set the immutable attribute
//     (chattr +i, FS_IOC_SETFLAGS) on the file and the folder, which stops root too.
// Each mechanism is verified before the test relies on it (open(O_WRONLY) must fail); if neither
// works on this file system the test is skipped with the reason.
#include <fcntl.h>
#include <linux/fs.h>
#include <sys/ioctl.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "magcal/immutable_file.hpp"
#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

using test::set_immutable;

bool kernel_refuses_writes(const std::string& file, const std::string& folder) {
  const int fd = ::open(file.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd >= 0) {
    ::close(fd);
    return false;
  }
  const std::string probe = folder + "/probe";
  const int created = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (created >= 0) {
    ::close(created);
    ::unlink(probe.c_str());
    return false;
  }
  return true;
}

// Makes a file and its folder unwritable for this process, and undoes it on destruction.
class ReadOnlyGuard {
 public:
  ReadOnlyGuard(std::string file, std::string folder)
      : file_(std::move(file)), folder_(std::move(folder)) {}
  ~ReadOnlyGuard() { restore(); }

  // Returns an empty string on success, else why it could not be done.
  std::string apply() {
    if (geteuid() != 0) {
      mechanism_ = "chmod";
      ::chmod(file_.c_str(), 0444);
      ::chmod(folder_.c_str(), 0555);
    } else {
      mechanism_ = "immutable attribute";
      if (!set_immutable(file_, true) || !set_immutable(folder_, true)) {
        restore();
        return std::string("FS_IOC_SETFLAGS immutable not supported here: ") + std::strerror(errno);
      }
    }
    if (!kernel_refuses_writes(file_, folder_)) {
      restore();
      return mechanism_ + " did not stop writes on this file system";
    }
    applied_ = true;
    return {};
  }
  void restore() {
    if (mechanism_ == "chmod") {
      ::chmod(folder_.c_str(), 0755);
      ::chmod(file_.c_str(), 0644);
    } else if (!mechanism_.empty()) {
      set_immutable(folder_, false);
      set_immutable(file_, false);
    }
    mechanism_.clear();
    applied_ = false;
  }

 private:
  std::string file_, folder_, mechanism_;
  bool applied_ = false;
};

using FaultsTest = SqliteTest;

TEST_F(FaultsTest, ReadOnlyDatabaseGivesReadOnlyStatusesAndRecovers) {
  auto db = open_db();
  ASSERT_TRUE(db);
  const Result<BatchRef> before = db->insert_batch(make_batch("dev", 1), make_calibration(true));
  ASSERT_TRUE(before.ok());
  const std::string folder = std::filesystem::path(db_path()).parent_path().string();
  {
    ReadOnlyGuard guard(db_path(), folder);
    const std::string why = guard.apply();
    if (!why.empty()) GTEST_SKIP() << "cannot make the database read-only here: " << why;

    EXPECT_EQ(db->check_writable().code, StatusCode::read_only);
    Result<BatchRef> refused = db->insert_batch(make_batch("dev", 2), make_calibration(true));
    EXPECT_EQ(refused.status.code, StatusCode::read_only) << refused.status.message;
    EXPECT_EQ(db->put_suit({"s", {}, 0}).status.code, StatusCode::read_only);
    EXPECT_EQ(db->insert_batches({make_batch("x", 1)}, {make_calibration(true)}).status.code,
              StatusCode::read_only);
    // Reads keep answering from what is stored.
    EXPECT_TRUE(db->ping().ok());
    EXPECT_EQ(db->current_calibration("dev").value->batch_id, before.value->batch_id);
    EXPECT_EQ(db->history("dev", 10, std::nullopt).value->items.size(), 1u);
  }
  EXPECT_TRUE(db->check_writable().ok());
  Result<BatchRef> after = db->insert_batch(make_batch("dev", 3), make_calibration(true));
  ASSERT_TRUE(after.ok()) << after.status.message;
  EXPECT_GE(db->stats().writer_reopens, 1u);  // the writer reopened its connection
  EXPECT_EQ(db->history("dev", 10, std::nullopt).value->items.size(), 2u);
  EXPECT_TRUE(db->verify().ok());
}

TEST_F(FaultsTest, OpeningAReadOnlyDatabaseIsReadOnly) {
  {
    auto db = open_db();
    ASSERT_TRUE(db);
  }
  const std::string folder = std::filesystem::path(db_path()).parent_path().string();
  ReadOnlyGuard guard(db_path(), folder);
  const std::string why = guard.apply();
  if (!why.empty()) GTEST_SKIP() << "cannot make the database read-only here: " << why;
  Result<std::unique_ptr<Database>> opened = Database::open({.path = db_path()});
  EXPECT_EQ(opened.status.code, StatusCode::read_only) << opened.status.message;
}

// A full disk, for real: a small tmpfs mounted for the test (needs CAP_SYS_ADMIN; skipped
// otherwise). Fill it with a spare file, upload until SQLite reports SQLITE_FULL, then free the
// space: uploads must have failed with read_only (never acknowledged) and must work again.
TEST_F(FaultsTest, FullDiskGivesReadOnlyAndRecoversWhenSpaceIsFreed) {
  constexpr const char* kTmpfsOptions = "size=3m";
  const std::filesystem::path mount_point = dir() / "small";
  std::filesystem::create_directories(mount_point);
  if (::mount("tmpfs", mount_point.c_str(), "tmpfs", 0, kTmpfsOptions) != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here (" << std::strerror(errno) << ")";
  }
  struct Unmount {
    std::string path;
    ~Unmount() { ::umount2(path.c_str(), MNT_DETACH); }
  } unmount{mount_point.string()};

  const std::string path = (mount_point / "magcal.db").string();
  Result<std::unique_ptr<Database>> opened = Database::open({.path = path});
  ASSERT_TRUE(opened.ok()) << opened.status.message;
  Database& db = **opened.value;
  ASSERT_TRUE(db.insert_batch(make_batch("dev", 1, 1000), make_calibration(true)).ok());
  const std::string spare = (mount_point / "spare").string();
  write_bytes(spare, std::string(2'500'000, 'x'));  // leaves a few hundred KiB

  Status failure;
  int acknowledged = 1;
  for (int i = 0; i < 500 && failure.ok(); ++i) {
    Result<BatchRef> ref = db.insert_batch(make_batch("dev", 2 + i, 1000), make_calibration(true));
    if (ref.ok()) ++acknowledged;
    failure = ref.status;
  }
  EXPECT_EQ(failure.code, StatusCode::read_only) << failure.message;
  EXPECT_NE(failure.message.find("full"), std::string::npos) << failure.message;  // SQLITE_FULL
  EXPECT_TRUE(db.ping().ok());

  std::filesystem::remove(spare);
  Result<BatchRef> after = db.insert_batch(make_batch("dev", 9999, 1000), make_calibration(true));
  ASSERT_TRUE(after.ok()) << after.status.message;
  EXPECT_EQ(db.history("dev", 1000, std::nullopt).value->items.size(),
            static_cast<size_t>(acknowledged + 1));
  EXPECT_TRUE(db.verify().ok());
}

TEST_F(FaultsTest, UncreatableFolderIsAnErrorNotACrash) {
  const std::string file = (dir() / "plain-file").string();
  write_bytes(file, "x");
  Result<std::unique_ptr<Database>> opened = Database::open({.path = file + "/sub/magcal.db"});
  EXPECT_FALSE(opened.ok());
  EXPECT_EQ(opened.status.code, StatusCode::io_error) << opened.status.message;
}

}  // namespace
}  // namespace magcal::storage::testing
