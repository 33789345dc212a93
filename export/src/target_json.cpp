// target_json.cpp — magcald's own export document (JSON), for clients that apply the calibration
// themselves.
//
// {"format": "magcald-calibration-export", "format_version": 1, "device_id", "batch_id",
//  "recorded_at", "magcald_version", "unit", "formula": "calibrated = matrix · (raw − offset)",
//  "offset": [3], "matrix": [[3]×3] (= alignment·soft_iron), "soft_iron": [[3]×3],
//  "alignment": [[3]×3] | null, "field_strength": F}
// Numbers are doubles written to round-trip exactly (nlohmann::json). Nothing is lost.
#include <nlohmann/json.hpp>

#include "render.hpp"

namespace magcal::exporting {
namespace {

nlohmann::ordered_json matrix_json(const Mat3& m) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (const Vec3& row : m) rows.push_back({row[0], row[1], row[2]});
  return rows;
}

}  // namespace

Rendered render_json(const RenderInput& input) {
  const Prepared& cal = input.calibration;
  const HeaderInfo& header = input.options.header;
  nlohmann::ordered_json doc;
  doc["format"] = "magcald-calibration-export";
  doc["format_version"] = 1;
  doc["device_id"] = header.device_id;
  doc["batch_id"] = header.batch_id ? nlohmann::ordered_json(*header.batch_id) : nullptr;
  doc["recorded_at"] = header.recorded_at;
  doc["magcald_version"] = header.magcald_version;
  doc["unit"] = cal.unit;
  doc["formula"] = "calibrated = matrix · (raw − offset)";
  doc["offset"] = {cal.offset[0], cal.offset[1], cal.offset[2]};
  doc["matrix"] = matrix_json(aligned_matrix(cal));
  doc["soft_iron"] = matrix_json(cal.soft_iron);
  doc["alignment"] = cal.alignment ? matrix_json(*cal.alignment) : nlohmann::ordered_json(nullptr);
  doc["field_strength"] = cal.field;
  doc["notes"] = input.notes;
  // Non-ASCII stays UTF-8; invalid UTF-8 in a header field is replaced rather than thrown on.
  std::string body =
      doc.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
  return ExportedFile{
      std::move(body), "application/json", input.stem + "-calibration.json", {}, input.notes};
}

}  // namespace magcal::exporting
