// Schema creation, version/application_id stamping and refusal of files that are not ours.
#include <filesystem>

#include "storage_test_support.hpp"

namespace magcal::storage::testing {
namespace {

using SchemaTest = SqliteTest;

TEST_F(SchemaTest, CreatesFolderAndStampsVersionAndApplicationId) {
  ASSERT_FALSE(std::filesystem::exists(std::filesystem::path(db_path()).parent_path()));
  {
    auto db = open_db();
    ASSERT_TRUE(db);
  }
  RawDb raw(db_path(), SQLITE_OPEN_READONLY);
  EXPECT_EQ(raw.scalar("PRAGMA user_version"), kSchemaVersion);
  EXPECT_EQ(raw.scalar("PRAGMA application_id"), static_cast<int32_t>(kApplicationId));
  EXPECT_EQ(raw.scalar("SELECT count(*) FROM pragma_journal_mode WHERE journal_mode = 'wal'"), 1);
  // Every table of ours is STRICT.
  EXPECT_EQ(raw.scalar("SELECT count(*) FROM pragma_table_list WHERE schema = 'main' AND "
                       "name NOT LIKE 'sqlite_%' AND strict = 0"),
            0);
  EXPECT_EQ(raw.scalar("SELECT count(*) FROM pragma_table_list WHERE schema = 'main' AND "
                       "name IN ('devices','batches','calibrations','suits','suit_members')"),
            5);
}

TEST_F(SchemaTest, ReopeningACurrentFileDoesNotMigrateAgain) {
  {
    auto db = open_db();
    ASSERT_TRUE(db);
    ASSERT_TRUE(db->insert_batch(make_batch("d", 1), make_calibration(true)).ok());
  }
  {
    auto db = open_db();
    ASSERT_TRUE(db);
    EXPECT_TRUE(db->verify().ok());
  }
  RawDb raw(db_path(), SQLITE_OPEN_READONLY);
  EXPECT_EQ(raw.scalar("SELECT count(*) FROM batches"), 1);
}

TEST_F(SchemaTest, RefusesNewerSchemaVersionWithoutTouchingTheFile) {
  {
    auto db = open_db();
    ASSERT_TRUE(db);
  }
  {
    RawDb raw(db_path());
    ASSERT_EQ(raw.exec("PRAGMA user_version = " + std::to_string(kSchemaVersion + 1)), SQLITE_OK);
    ASSERT_EQ(raw.exec("PRAGMA journal_mode = DELETE"), SQLITE_OK);  // no -wal to confuse bytes
  }
  const std::string before = read_bytes(db_path());
  Result<std::unique_ptr<Database>> opened = Database::open({.path = db_path()});
  EXPECT_EQ(opened.status.code, StatusCode::too_new) << opened.status.message;
  EXPECT_NE(opened.status.message.find("newer"), std::string::npos);
  EXPECT_EQ(read_bytes(db_path()), before);
}

TEST_F(SchemaTest, RefusesForeignApplicationIdWithoutTouchingTheFile) {
  std::filesystem::create_directories(std::filesystem::path(db_path()).parent_path());
  {
    RawDb raw(db_path());
    ASSERT_EQ(raw.exec("PRAGMA application_id = 1234; CREATE TABLE other(x); "
                       "INSERT INTO other VALUES (1)"),
              SQLITE_OK);
  }
  const std::string before = read_bytes(db_path());
  Result<std::unique_ptr<Database>> opened = Database::open({.path = db_path()});
  EXPECT_EQ(opened.status.code, StatusCode::corrupt);
  EXPECT_NE(opened.status.message.find("application_id"), std::string::npos)
      << opened.status.message;
  EXPECT_EQ(read_bytes(db_path()), before);
}

TEST_F(SchemaTest, RefusesSomeoneElsesDatabaseWithoutApplicationId) {
  std::filesystem::create_directories(std::filesystem::path(db_path()).parent_path());
  {
    RawDb raw(db_path());
    ASSERT_EQ(raw.exec("CREATE TABLE notes(x)"), SQLITE_OK);
  }
  const std::string before = read_bytes(db_path());
  Result<std::unique_ptr<Database>> opened = Database::open({.path = db_path()});
  EXPECT_EQ(opened.status.code, StatusCode::corrupt) << opened.status.message;
  EXPECT_EQ(read_bytes(db_path()), before);
}

TEST_F(SchemaTest, RefusesANonSqliteFileByteForByte) {
  std::string junk = "x,y,z\n1,2,3\n";
  for (int i = 0; i < 5000; ++i) junk += static_cast<char>(i * 31 % 251);
  write_bytes(db_path(), junk);
  Result<std::unique_ptr<Database>> opened = Database::open({.path = db_path()});
  EXPECT_EQ(opened.status.code, StatusCode::corrupt);
  EXPECT_NE(opened.status.message.find("not a SQLite database"), std::string::npos)
      << opened.status.message;
  EXPECT_EQ(read_bytes(db_path()), junk);
  EXPECT_FALSE(std::filesystem::exists(db_path() + "-wal"));
  EXPECT_FALSE(std::filesystem::exists(db_path() + "-journal"));
}

TEST_F(SchemaTest, RefusesAShortFileThatIsNotSqlite) {
  write_bytes(db_path(), "SQLite");  // a prefix of the header is still not a database
  EXPECT_EQ(Database::open({.path = db_path()}).status.code, StatusCode::corrupt);
  EXPECT_EQ(read_bytes(db_path()), "SQLite");
}

TEST_F(SchemaTest, AnEmptyFileBecomesADatabase) {
  write_bytes(db_path(), "");
  auto db = open_db();
  ASSERT_TRUE(db);
  EXPECT_TRUE(db->insert_batch(make_batch("d", 1), make_calibration(true)).ok());
}

TEST_F(SchemaTest, QuickCheckFailureIsCorrupt) {
  {
    auto db = open_db();
    ASSERT_TRUE(db);
    for (int i = 0; i < 50; ++i) {
      ASSERT_TRUE(db->insert_batch(make_batch("dev-" + std::to_string(i % 5), i + 1, 200),
                                   make_calibration(true))
                      .ok());
    }
  }  // closing checkpoints (TRUNCATE): everything is in the main file
  {
    RawDb raw(db_path());
    ASSERT_EQ(raw.exec("PRAGMA journal_mode = DELETE"), SQLITE_OK);
  }
  std::string bytes = read_bytes(db_path());
  constexpr size_t kPage = 4096;
  ASSERT_GT(bytes.size(), 8 * kPage);
  // Scribble over the b-tree header of page 3 onwards (page 1 holds the header and schema).
  for (size_t page = 2; page < 6; ++page) {
    for (size_t i = 0; i < 64; ++i) bytes[page * kPage + i] = static_cast<char>(0x5a);
  }
  write_bytes(db_path(), bytes);
  Result<std::unique_ptr<Database>> opened = Database::open({.path = db_path()});
  EXPECT_EQ(opened.status.code, StatusCode::corrupt) << opened.status.message;
  EXPECT_EQ(read_bytes(db_path()), bytes);
}

TEST_F(SchemaTest, StatusCodesHaveNames) {
  EXPECT_EQ(to_string(StatusCode::read_only), "read_only");
  EXPECT_EQ(to_string(StatusCode::too_new), "too_new");
  EXPECT_EQ(to_string(StatusCode::shutting_down), "shutting_down");
}

}  // namespace
}  // namespace magcal::storage::testing
