// imu_frame.cpp — whether a calibration may be applied (magcal/alignment.hpp,
// refused_calibration_problem: in any frame) and whether the field in the IMU frame may be used
// (imu_frame_problem): the rules and their sentences, in one place for the CLI and the API.
//
// The sentences name the subject and, where there is one, what fixes it: a magnetometer-only
// batch needs a 6-column recording; an alignment that is not identified gives its reasons (the
// wire names of Reason) and its first note, which says what to record differently.
#include <string>
#include <utility>

#include "magcal/alignment.hpp"

namespace magcal {

std::string reasons_text(const std::vector<Reason>& reasons) {
  std::string out;
  for (Reason r : reasons) {
    if (!out.empty()) out += ", ";
    out += to_string(r);
  }
  return out;
}

std::string_view to_string(ImuFrameRefusal refusal) {
  switch (refusal) {
    case ImuFrameRefusal::no_alignment: return "no-alignment";
    case ImuFrameRefusal::alignment_not_identified: return "alignment-not-identified";
    case ImuFrameRefusal::refused_calibration: return "refused-calibration";
  }
  return "unknown";
}

std::optional<std::string> refused_calibration_problem(const Calibration& calibration,
                                                       std::string_view subject) {
  if (calibration.accepted) return std::nullopt;
  return "the calibration of " + std::string(subject) +
         " is refused: " + reasons_text(calibration.reasons);
}

std::optional<ImuFrameProblem> imu_frame_problem(const Calibration& calibration,
                                                 const std::optional<Alignment>& alignment,
                                                 std::string_view subject) {
  const std::string who(subject);
  if (!alignment)
    return ImuFrameProblem{ImuFrameRefusal::no_alignment,
                           who +
                               " has no alignment with the accelerometer (it was fitted from "
                               "magnetometer samples only; upload a 6-column mx,my,mz,ax,ay,az "
                               "recording)"};
  if (!alignment->identified) {
    std::string why = reasons_text(alignment->reasons);
    if (!alignment->notes.empty()) why += " - " + alignment->notes.front();
    return ImuFrameProblem{ImuFrameRefusal::alignment_not_identified,
                           "the alignment of " + who + " is not identified: " + why};
  }
  if (auto refused = refused_calibration_problem(calibration, subject))
    return ImuFrameProblem{ImuFrameRefusal::refused_calibration, std::move(*refused)};
  return std::nullopt;
}

}  // namespace magcal
