// exports.cpp — the export routes: one device's calibration, or every device of a suit, in the
// file format a firmware or library loads (magcal/export.hpp renders; this file maps HTTP to it).
//
// A device export selects its calibration exactly as GET …/calibration does (selection.hpp: at,
// policy, temperature_c), then hands it to export_calibration() with the options of the query:
//   target (required), instance, device_id_param, counts_per_ut, mavlink_system_id,
//   mavlink_component_id.
// The reply is the file: the target's Content-Type, `Content-Disposition: attachment;
// filename="…"` (the exporter's name, [A-Za-z0-9._-] only, so RFC 6266's quoted form needs no
// escaping), and one `Magcal-Export-Lost` header per thing the target cannot represent (some
// bodies cannot carry comments), encoded by wire::encode_header_text.
//
// Errors: the exporter's request errors (unknown target, an option the target does not take or
// out of its range) → 400 with the exporter's slug; what this calibration cannot become (counts
// without counts_per_ut, an unrepresentable alignment, a value beyond the target's field) → 422.
// A stored document (calibration or alignment block) that does not read back → 503, in either
// frame and for any member of a suit (read_stored_document: a server-side fault).
//
// ETag: strong, over everything the representation is made of — body, content type, file name
// and the lost sentences — so two answers with the same tag are byte-identical in all of them.
// A suit export (GET /v1/suits/{id}/calibration/export) puts every member's current calibration
// into one ustar archive with MANIFEST.txt (export_suit). A member without an accepted calibration
// makes it a 422 `members-without-calibration` naming every such member — an archive silently
// short of a tracker would be loaded as if complete — unless ?skip_uncalibrated=true, which
// leaves them out and says so in a Magcal-Export-Lost header per member. The archive's member
// times are the newest member calibration's creation time, so the same calibrations give the same
// bytes (and ETag).
//
// Frame. ?frame=mag (the default) exports A·(raw − b), the magnetometer's own axes, exactly as
// before frames existed (same bytes, same ETag). ?frame=imu exports R·A·(raw − b) with R the
// stored `alignment.matrix` of the selected calibration (of each member, for a suit), under the
// rule every consumer of R follows (magcal/alignment.hpp imu_frame_problem): no alignment → 422
// no-alignment, an alignment not identified → 422 alignment-not-identified. What the target then
// cannot hold (a reflection, no right angle within tolerance for ArduPilot/PX4) is the exporter's
// 422 alignment-not-representable. Any other frame value → 400. The imu tag also covers the frame,
// so a file whose bytes happened to equal the mag one's still gets its own ETag.
// Suit: members whose alignment cannot be used make a frame=imu export a 422
// members-without-alignment naming every such member with its reason (an archive in the IMU frame
// that silently held one tracker in its magnetometer's axes would be fused wrong); with
// skip_uncalibrated=true they are left out like members without a calibration — for this export
// they have no calibration in the frame asked for — each named in a Magcal-Export-Lost header.
#include <algorithm>
#include <limits>

#include "handlers.hpp"
#include "magcal/export.hpp"
#include "magcal/wire.hpp"
#include "selection.hpp"

namespace magcal::api::exports {
namespace {

namespace ex = magcal::exporting;

#ifndef MAGCALD_VERSION
#error "MAGCALD_VERSION must be defined by the build (the project version)"
#endif

// "ardupilot, px4, …" for the problem detail of a missing target.
std::string target_list() {
  std::string list;
  for (ex::Target t : ex::all_targets()) {
    if (!list.empty()) list += ", ";
    list += ex::to_string(t);
  }
  return list;
}

// The exporter's options from the query (everything but the header), or the 400 problem.
std::variant<ex::ExportOptions, Problem> parse_options(const Query& query) {
  ex::ExportOptions options;
  std::optional<std::string> target = query_value(query, "target");
  if (!target)
    return Problem{400, "invalid-parameter", "target is required: one of " + target_list()};
  options.target = *target;
  constexpr int64_t kIntMin = std::numeric_limits<int>::min();
  constexpr int64_t kIntMax = std::numeric_limits<int>::max();
  auto instance = query_integer(query, "instance", kIntMin, kIntMax);
  if (auto* p = std::get_if<Problem>(&instance)) return *p;
  if (auto* n = std::get_if<int64_t>(&instance)) options.instance = static_cast<int>(*n);
  auto id = query_integer(query, "device_id_param", std::numeric_limits<int64_t>::min(),
                          std::numeric_limits<int64_t>::max());
  if (auto* p = std::get_if<Problem>(&id)) return *p;
  if (auto* n = std::get_if<int64_t>(&id)) options.device_id_param = *n;
  auto counts = query_number(query, "counts_per_ut");
  if (auto* p = std::get_if<Problem>(&counts)) return *p;
  if (auto* x = std::get_if<double>(&counts)) options.counts_per_ut = *x;
  for (auto [name, field] : {std::pair{"mavlink_system_id", &options.mavlink_system_id},
                             std::pair{"mavlink_component_id", &options.mavlink_component_id}}) {
    auto value = query_integer(query, name, kIntMin, kIntMax);
    if (auto* p = std::get_if<Problem>(&value)) return *p;
    if (auto* n = std::get_if<int64_t>(&value)) *field = static_cast<int>(*n);
  }
  return options;
}

// The axes an export is written in (see the header).
enum class Frame { mag, imu };

// ?frame=mag|imu (default mag), or the 400 problem.
std::variant<Frame, Problem> parse_frame(const Query& query) {
  std::optional<std::string> text = query_value(query, "frame");
  if (!text || *text == "mag") return Frame::mag;
  if (*text == "imu") return Frame::imu;
  return Problem{400, "invalid-parameter",
                 "frame must be mag (the magnetometer's axes, the default) or imu (the "
                 "accelerometer's, through the stored alignment)"};
}

// The alignment matrix a frame=imu export applies to a stored document (read_stored_document),
// or the shared rule's refusal (`subject` names the calibration in its sentence).
std::variant<Mat3, ImuFrameProblem> imu_alignment(const StoredDocument& document,
                                                  const std::string& subject) {
  if (auto problem = imu_frame_problem(document.calibration, document.alignment, subject))
    return *problem;
  return document.alignment->matrix;
}

// The 422 of a refusal of the shared rule, its slug the rule's.
Problem problem_from_imu_frame(const ImuFrameProblem& problem) {
  return Problem{422, std::string(to_string(problem.code)), "frame=imu: " + problem.detail};
}

Problem problem_from_export(const ex::ExportError& error) {
  return Problem{ex::is_request_error(error.code) ? 400 : 422,
                 std::string(ex::to_string(error.code)), error.detail};
}

// The 200 reply carrying an exported file, with its ETag (304 on If-None-Match). The tag of a
// frame=imu file also covers the frame; a mag file's is what it was before frames existed.
Reply file_reply(const ex::ExportedFile& file, Frame frame, std::string_view if_none_match) {
  Reply reply = json_reply(200, file.body);
  reply.content_type = file.content_type;
  reply.headers.emplace_back("Content-Disposition",
                             "attachment; filename=\"" + file.filename + "\"");
  std::string tagged = file.body;
  for (const std::string* part : {&file.content_type, &file.filename}) tagged += '\0' + *part;
  for (const std::string& sentence : file.lost) {
    reply.headers.emplace_back("Magcal-Export-Lost", wire::encode_header_text(sentence));
    tagged += '\0' + sentence;
  }
  if (frame == Frame::imu) tagged += std::string_view("\0frame=imu", 10);
  return with_etag(std::move(reply), strong_etag(tagged), if_none_match);
}

ex::HeaderInfo header_of(const storage::CalibrationRow& row) {
  return ex::HeaderInfo{row.device_id, row.batch_id, wire::format_rfc3339(row.recorded_at_us),
                        MAGCALD_VERSION};
}

// ?skip_uncalibrated=true|false (default false), or the 400 problem.
std::variant<bool, Problem> parse_skip(const Query& query) {
  std::optional<std::string> text = query_value(query, "skip_uncalibrated");
  if (!text || *text == "false") return false;
  if (*text == "true") return true;
  return Problem{400, "invalid-parameter", "skip_uncalibrated must be true or false"};
}

// One member's current calibration, read back; nullopt when it has no accepted one.
struct MemberCalibration {
  storage::CalibrationRow row;
  StoredDocument document;
};
std::variant<std::optional<MemberCalibration>, Problem> member_calibration(
    ServiceContext& context, const std::string& device_id) {
  auto row = context.db.current_calibration(device_id);
  if (!row.ok() && row.status.code == storage::StatusCode::not_found)
    return std::optional<MemberCalibration>{};
  if (!row.ok()) return storage_failure(context, row.status);
  auto document = read_stored_document(*row.value);
  if (auto* p = std::get_if<Problem>(&document)) return *p;
  return std::optional<MemberCalibration>{
      MemberCalibration{*row.value, std::move(std::get<StoredDocument>(document))}};
}

// The members an export renders, each with the alignment it applies (nullopt: the magnetometer's
// frame), and for frame=imu the members left aside, one "slug: sentence naming the device" each.
struct ExportedMembers {
  std::vector<MemberCalibration> members;
  std::vector<std::optional<Mat3>> alignments;  // parallel to members
  std::vector<std::string> unusable;
};

// frame=imu: each member's stored alignment under the shared rule; those it refuses move to
// `unusable`.
ExportedMembers with_alignments(std::vector<MemberCalibration> found) {
  ExportedMembers out;
  for (MemberCalibration& m : found) {
    auto matrix = imu_alignment(m.document, "device '" + m.row.device_id + "'");
    if (auto* r = std::get_if<ImuFrameProblem>(&matrix)) {
      out.unusable.push_back(std::string(to_string(r->code)) + ": " + r->detail);
      continue;
    }
    out.alignments.push_back(std::get<Mat3>(matrix));
    out.members.push_back(std::move(m));
  }
  return out;
}

}  // namespace

Reply device(ServiceContext& context, const ApiRequest& request) {
  const std::string& device_id = request.params.device_id;
  if (!wire::valid_id(device_id)) return invalid_id("device_id");
  auto options = parse_options(*request.query);
  if (auto* p = std::get_if<Problem>(&options)) return problem_reply(*p);
  auto selector = parse_calibration_selector(*request.query);
  if (auto* p = std::get_if<Problem>(&selector)) return problem_reply(*p);
  auto frame = parse_frame(*request.query);
  if (auto* p = std::get_if<Problem>(&frame)) return problem_reply(*p);
  ex::ExportOptions& o = std::get<ex::ExportOptions>(options);
  // A target name the exporter does not know is the client's mistake whatever is stored: say so
  // before looking the device up (a 400 must not depend on the device having a calibration).
  if (!ex::parse_target(o.target))
    return problem_reply({400, std::string(ex::to_string(ex::ExportErrorCode::unknown_target)),
                          "unknown target; one of " + target_list()});
  auto selected = select_calibration(context, device_id, std::get<CalibrationSelector>(selector));
  if (auto* p = std::get_if<Problem>(&selected)) return problem_reply(*p);
  SelectedCalibration& chosen = std::get<SelectedCalibration>(selected);
  auto read = selected_document(chosen);
  if (auto* unreadable = std::get_if<Problem>(&read)) return problem_reply(*unreadable);
  const StoredDocument& document = std::get<StoredDocument>(read);
  std::optional<Mat3> alignment;
  if (std::get<Frame>(frame) == Frame::imu) {
    auto matrix = imu_alignment(document, "device '" + device_id + "'");
    if (auto* r = std::get_if<ImuFrameProblem>(&matrix))
      return problem_reply(problem_from_imu_frame(*r));
    alignment = std::get<Mat3>(matrix);
  }
  o.header = header_of(chosen.row);
  ex::ExportResult result = ex::export_calibration(document.calibration, alignment, o);
  if (auto* e = std::get_if<ex::ExportError>(&result))
    return problem_reply(problem_from_export(*e));
  return file_reply(std::get<ex::ExportedFile>(result), std::get<Frame>(frame),
                    request.if_none_match);
}

}  // namespace magcal::api::exports

namespace magcal::api::exports {

Reply suit(ServiceContext& context, const ApiRequest& request) {
  const std::string& suit_id = request.params.suit_id;
  if (!wire::valid_id(suit_id)) return invalid_id("suit_id");
  auto options = parse_options(*request.query);
  if (auto* p = std::get_if<Problem>(&options)) return problem_reply(*p);
  auto skip = parse_skip(*request.query);
  if (auto* p = std::get_if<Problem>(&skip)) return problem_reply(*p);
  auto frame = parse_frame(*request.query);
  if (auto* p = std::get_if<Problem>(&frame)) return problem_reply(*p);
  ex::ExportOptions& o = std::get<ex::ExportOptions>(options);
  if (!ex::parse_target(o.target))
    return problem_reply({400, std::string(ex::to_string(ex::ExportErrorCode::unknown_target)),
                          "unknown target; one of " + target_list()});
  auto suit = context.db.get_suit(suit_id);
  if (!suit.ok())
    return problem_reply(
        storage_failure(context, suit.status, "not-found", "no suit '" + suit_id + "'"));

  std::vector<MemberCalibration> found;
  std::vector<std::string> missing;
  for (const storage::SuitMember& member : suit.value->members) {
    auto read = member_calibration(context, member.device_id);
    if (auto* p = std::get_if<Problem>(&read)) return problem_reply(*p);
    auto& calibration = std::get<std::optional<MemberCalibration>>(read);
    if (calibration)
      found.push_back(std::move(*calibration));
    else
      missing.push_back(member.device_id);
  }
  std::string missing_list;
  for (const std::string& id : missing)
    missing_list += (missing_list.empty() ? "'" : ", '") + id + "'";
  if (!missing.empty() && !std::get<bool>(skip))
    return problem_reply({422, "members-without-calibration",
                          "suit '" + suit_id + "': no accepted calibration for device " +
                              missing_list + " (skip_uncalibrated=true exports the others)"});
  if (found.empty())
    return problem_reply({422, "members-without-calibration",
                          "suit '" + suit_id + "' has no member with an accepted calibration"});

  ExportedMembers exported;
  exported.alignments.resize(found.size());  // the magnetometer's frame unless frame=imu
  exported.members = std::move(found);
  if (std::get<Frame>(frame) == Frame::imu) {
    exported = with_alignments(std::move(exported.members));
    if (!exported.unusable.empty() && !std::get<bool>(skip)) {
      std::string list;
      for (const std::string& u : exported.unusable) list += (list.empty() ? "" : "; ") + u;
      return problem_reply({422, "members-without-alignment",
                            "suit '" + suit_id + "', frame=imu: no usable alignment for " + list +
                                " (skip_uncalibrated=true exports the others)"});
    }
    if (exported.members.empty())
      return problem_reply(
          {422, "members-without-alignment",
           "suit '" + suit_id + "' has no member whose calibration is usable in the IMU frame"});
  }

  ex::SuitExportOptions suit_options;
  suit_options.suit_id = suit_id;
  suit_options.member_options = o;
  suit_options.member_options.header.magcald_version = MAGCALD_VERSION;
  std::vector<ex::SuitMember> members;
  int64_t newest_us = 0;
  for (std::size_t i = 0; i < exported.members.size(); ++i) {
    const MemberCalibration& m = exported.members[i];
    members.push_back(ex::SuitMember{&m.document.calibration, exported.alignments[i],
                                     header_of(m.row), std::nullopt});
    newest_us = std::max(newest_us, m.row.created_at_us);
  }
  suit_options.archive_mtime = newest_us / 1'000'000;
  ex::ExportResult result = ex::export_suit(members, suit_options);
  if (auto* e = std::get_if<ex::ExportError>(&result))
    return problem_reply(problem_from_export(*e));
  ex::ExportedFile& archive = std::get<ex::ExportedFile>(result);
  for (const std::string& id : missing)
    archive.lost.push_back("device '" + id +
                           "' has no accepted calibration and is not in the archive");
  for (const std::string& u : exported.unusable) archive.lost.push_back("not in the archive, " + u);
  return file_reply(archive, std::get<Frame>(frame), request.if_none_match);
}

}  // namespace magcal::api::exports
