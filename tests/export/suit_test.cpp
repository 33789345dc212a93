// Suit export: one ustar archive with MANIFEST.txt and every device's file. The archive is read
// back by a reader written here from the ustar layout (header checksum, octal size, 512-byte
// blocks) and, where the system has it, by the real GNU tar.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "magcal/export.hpp"
#include "target_models.hpp"

namespace magcal::exporting {
namespace {

struct Entry {
  std::string name, data;
};

// POSIX ustar: 512-byte header (name at 0, size at 124 octal, chksum at 148 over the header with
// that field as spaces, magic "ustar" at 257), data padded to 512, two zero blocks at the end.
std::vector<Entry> read_ustar(const std::string& archive) {
  std::vector<Entry> entries;
  EXPECT_EQ(archive.size() % 512, 0u);
  for (std::size_t at = 0; at + 512 <= archive.size();) {
    const std::string header = archive.substr(at, 512);
    if (header == std::string(512, '\0')) break;
    EXPECT_EQ(header.substr(257, 5), "ustar");
    unsigned sum = 0;
    for (std::size_t i = 0; i < 512; ++i)
      sum += (i >= 148 && i < 156) ? ' ' : static_cast<unsigned char>(header[i]);
    EXPECT_EQ(std::strtoul(header.substr(148, 7).c_str(), nullptr, 8), sum) << "checksum";
    const std::size_t size = std::strtoul(header.substr(124, 12).c_str(), nullptr, 8);
    entries.push_back({header.substr(0, header.find('\0')), archive.substr(at + 512, size)});
    at += 512 + (size + 511) / 512 * 512;
  }
  return entries;
}

Calibration calibration(double bx) {
  Calibration c;
  c.unit = Unit::microtesla;
  c.offset = {bx, -12.0, 30.5};
  c.soft_iron = {{{1.1, 0.05, 0.0}, {0.05, 0.92, 0.01}, {0.0, 0.01, 0.99}}};
  c.field_strength = 48.0;
  c.accepted = true;
  return c;
}

TEST(SuitExport, OneArchiveHoldsTheManifestAndEachDevicesFile) {
  const Calibration a = calibration(10), b = calibration(20), c = calibration(30);
  const std::vector<SuitMember> members{
      {&a, std::nullopt, {"imu:01", 1, "2026-12-14T09:30:00Z", ""}, 11},
      {&b, std::nullopt, {"imu_01", 2, "2026-12-14T09:31:00Z", ""}, std::nullopt},
      {&c, std::nullopt, {"imu-03", 3, "2026-12-14T09:32:00Z", ""}, std::nullopt},
  };
  SuitExportOptions options;
  options.suit_id = "suit-a";
  options.member_options.target = "ardupilot";
  options.member_options.header.magcald_version = "0.1.0";
  options.archive_mtime = 1'800'000'000;
  const ExportResult result = export_suit(members, options);
  ASSERT_TRUE(std::holds_alternative<ExportedFile>(result)) << std::get<ExportError>(result).detail;
  const ExportedFile& archive = std::get<ExportedFile>(result);
  EXPECT_EQ(archive.content_type, "application/x-tar");
  EXPECT_EQ(archive.filename, "suit-a-ardupilot.tar");

  const std::vector<Entry> entries = read_ustar(archive.body);
  ASSERT_EQ(entries.size(), 4u);
  EXPECT_EQ(entries[0].name, "MANIFEST.txt");
  // "imu:01" and "imu_01" both sanitise to imu_01: the second gets "-2".
  EXPECT_EQ(entries[1].name, "imu_01-ardupilot.parm");
  EXPECT_EQ(entries[2].name, "imu_01-ardupilot-2.parm");
  EXPECT_EQ(entries[3].name, "imu-03-ardupilot.parm");
  for (const char* text : {"suit: suit-a", "target: ardupilot", "imu:01: imu_01-ardupilot.parm",
                           "imu-03: imu-03-ardupilot.parm", "magcald version: 0.1.0"})
    EXPECT_NE(entries[0].data.find(text), std::string::npos) << text;

  // Each member is exactly the single-device export of that device.
  for (std::size_t i = 0; i < members.size(); ++i) {
    ExportOptions single = options.member_options;
    single.header = members[i].header;
    single.header.magcald_version = "0.1.0";
    single.device_id_param = members[i].device_id_param;
    const ExportResult one = export_calibration(*members[i].calibration, std::nullopt, single);
    EXPECT_EQ(entries[i + 1].data, std::get<ExportedFile>(one).body) << i;
  }
  const auto params = target_models::parse_mission_planner(entries[1].data);
  EXPECT_EQ(params.at("COMPASS_DEV_ID"), 11.0);
  EXPECT_EQ(params.at("COMPASS_OFS_X"), -100.0);  // −10 µT, added, in mG
  EXPECT_FALSE(archive.notes.empty());
  EXPECT_EQ(archive.notes.front().rfind("device 'imu:01': ", 0), 0u) << archive.notes.front();

  // The real tar, where installed, lists the same members.
  if (std::system("tar --version > /dev/null 2>&1") != 0) GTEST_SKIP() << "no tar on this system";
  const auto dir =
      std::filesystem::temp_directory_path() / ("magcal-suit-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "suit.tar";
  std::ofstream(path, std::ios::binary) << archive.body;
  const std::string command = "tar -tf '" + path.string() + "' > '" + (dir / "list").string() + "'";
  EXPECT_EQ(std::system(command.c_str()), 0);
  std::ifstream list(dir / "list");
  std::vector<std::string> names;
  for (std::string line; std::getline(list, line);) names.push_back(line);
  std::filesystem::remove_all(dir);
  ASSERT_EQ(names.size(), 4u);
  for (std::size_t i = 0; i < names.size(); ++i) EXPECT_EQ(names[i], entries[i].name);
}

TEST(SuitExport, OneMemberThatCannotBeExportedFailsTheWholeSuitNamingIt) {
  const Calibration good = calibration(10);
  Calibration refused = calibration(20);
  refused.accepted = false;
  const std::vector<SuitMember> members{
      {&good, std::nullopt, {"imu-01", 1, "", ""}, std::nullopt},
      {&refused, std::nullopt, {"imu-02", 2, "", ""}, std::nullopt}};
  SuitExportOptions options;
  options.suit_id = "suit-a";
  options.member_options.target = "fusion";
  const ExportResult result = export_suit(members, options);
  ASSERT_TRUE(std::holds_alternative<ExportError>(result));
  const ExportError& e = std::get<ExportError>(result);
  EXPECT_EQ(e.code, ExportErrorCode::refused_calibration);
  EXPECT_EQ(e.detail.rfind("device 'imu-02': ", 0), 0u) << e.detail;
  EXPECT_EQ(std::get<ExportError>(export_suit({}, options)).code, ExportErrorCode::invalid_option);
}

}  // namespace
}  // namespace magcal::exporting
