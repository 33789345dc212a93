// One SQLite file, one process: a second open of the same file — from another process or from
// this one — is refused with busy and a message naming the holder, while `magcald backup`'s
// backup_file keeps working; the lock goes with the holder, also when it is SIGKILLed.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

using ProcessLockTest = SqliteTest;

TEST_F(ProcessLockTest, SecondOpenOfTheSameFileIsRefusedWhileTheFirstIsOpen) {
  auto first = open_db();
  ASSERT_TRUE(first);
  ASSERT_TRUE(first->insert_batch(make_batch("dev", 1), make_calibration(true)).ok());
  Result<std::unique_ptr<Database>> second = Database::open({.path = db_path()});
  EXPECT_EQ(second.status.code, StatusCode::busy);
  EXPECT_NE(second.status.message.find("in use by another magcald process"), std::string::npos)
      << second.status.message;
  EXPECT_NE(second.status.message.find("pid " + std::to_string(getpid())), std::string::npos)
      << second.status.message;
  // A backup does not need the lock.
  EXPECT_TRUE(backup_file(db_path(), (dir() / "copy.db").string()).ok());
  first.reset();
  EXPECT_TRUE(open_db()) << "the lock is released when the database closes";
}

TEST_F(ProcessLockTest, AKilledHolderLeavesTheFileOpenable) {
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    Result<std::unique_ptr<Database>> held = Database::open({.path = db_path()});
    const char byte = held.ok() ? 1 : 0;
    if (write(ready[1], &byte, 1) != 1) _exit(1);
    pause();
    _exit(0);
  }
  char byte = 0;
  ASSERT_EQ(read(ready[0], &byte, 1), 1);
  ASSERT_EQ(byte, 1) << "the child could not open the database";
  EXPECT_EQ(Database::open({.path = db_path()}).status.code, StatusCode::busy);
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  close(ready[0]);
  close(ready[1]);
  EXPECT_TRUE(open_db());
}

}  // namespace
}  // namespace magcal::storage::testing
