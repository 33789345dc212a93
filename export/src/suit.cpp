// suit.cpp — export_suit(): every device of a suit in one ustar archive plus MANIFEST.txt.
// Why an archive and not one long text: the targets' files are separate by nature (one parameter
// file per vehicle, one snippet per tracker), and a tar of them unpacks with tools every user has.
#include <set>
#include <string>

#include "magcal/export.hpp"
#include "tar.hpp"
#include "text.hpp"

namespace magcal::exporting {
namespace {

// "imu-01-ardupilot.parm" → "imu-01-ardupilot-2.parm" for the second member of that name.
std::string unique_name(const std::string& name, std::set<std::string>& taken) {
  if (taken.insert(name).second) return name;
  const std::size_t dot = name.rfind('.');
  const std::string stem = dot == std::string::npos ? name : name.substr(0, dot);
  const std::string ext = dot == std::string::npos ? "" : name.substr(dot);
  for (int k = 2;; ++k) {
    std::string candidate = stem + "-" + std::to_string(k) + ext;
    if (taken.insert(candidate).second) return candidate;
  }
}

}  // namespace

ExportResult export_suit(std::span<const SuitMember> members, const SuitExportOptions& options) {
  if (members.empty())
    return ExportError{ExportErrorCode::invalid_option, "the suit has no devices to export"};
  std::vector<TarMember> files;
  std::set<std::string> taken{"MANIFEST.txt"};
  ExportedFile archive;
  std::string manifest = "magcald suit export\nsuit: " + comment_safe(options.suit_id) +
                         "\ntarget: " + comment_safe(options.member_options.target) + "\n";
  if (!options.member_options.header.magcald_version.empty())
    manifest +=
        "magcald version: " + comment_safe(options.member_options.header.magcald_version) + "\n";
  manifest += "devices: " + std::to_string(members.size()) + "\n";

  for (const SuitMember& member : members) {
    const std::string who = "device '" + comment_safe(member.header.device_id) + "'";
    if (member.calibration == nullptr)
      return ExportError{ExportErrorCode::invalid_option, who + " has no calibration"};
    ExportOptions member_options = options.member_options;
    member_options.header = member.header;
    if (member_options.header.magcald_version.empty())
      member_options.header.magcald_version = options.member_options.header.magcald_version;
    member_options.device_id_param = member.device_id_param;
    ExportResult result = export_calibration(*member.calibration, member.alignment, member_options);
    if (auto* failure = std::get_if<ExportError>(&result))
      return ExportError{failure->code, who + ": " + failure->detail};
    ExportedFile& file = std::get<ExportedFile>(result);
    const std::string name = unique_name(file.filename, taken);
    manifest += "\n" + comment_safe(member.header.device_id) + ": " + name + "\n";
    for (const std::string& s : file.lost) {
      manifest += "  lost: " + comment_safe(s) + "\n";
      archive.lost.push_back(who + ": " + s);
    }
    for (const std::string& s : file.notes) {
      manifest += "  note: " + comment_safe(s) + "\n";
      archive.notes.push_back(who + ": " + s);
    }
    files.push_back({name, std::move(file.body)});
  }
  files.insert(files.begin(), TarMember{"MANIFEST.txt", std::move(manifest)});
  archive.body = write_ustar(files, options.archive_mtime);
  archive.content_type = "application/x-tar";
  archive.filename =
      file_stem(options.suit_id) + "-" + file_stem(options.member_options.target) + ".tar";
  return archive;
}

}  // namespace magcal::exporting
