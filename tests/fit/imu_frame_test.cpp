// imu_frame_test.cpp — the IMU-frame rule's sentences (magcal/alignment.hpp imu_frame_problem) and
// the one joiner of reason names they and the CLI use (reasons_text): the wire names, in the
// calibration's order, separated by ", ".
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "magcal/alignment.hpp"

namespace magcal {
namespace {

TEST(ReasonsText, WireNamesInOrderJoinedByCommaSpace) {
  EXPECT_EQ(reasons_text({}), "");
  EXPECT_EQ(reasons_text({Reason::inconsistent_dip}), "inconsistent_dip");
  EXPECT_EQ(reasons_text({Reason::residual_too_high, Reason::insufficient_coverage,
                          Reason::alignment_unobservable}),
            "residual_too_high, insufficient_coverage, alignment_unobservable");
}

// Each refusal of the rule lists its reasons with that joiner, so a reason reads the same in the
// server's 422 detail and in every line the CLI prints.
TEST(ImuFrameProblem, RefusalsListTheirReasonsWithTheJoiner) {
  Calibration calibration;
  calibration.accepted = true;
  Alignment alignment;
  alignment.identified = false;
  alignment.reasons = {Reason::alignment_unobservable, Reason::inconsistent_dip};
  alignment.notes = {"turn the sensor about a horizontal axis too"};
  auto problem = imu_frame_problem(calibration, alignment, "device 'imu-07'");
  ASSERT_TRUE(problem);
  EXPECT_EQ(problem->code, ImuFrameRefusal::alignment_not_identified);
  EXPECT_EQ(problem->detail,
            "the alignment of device 'imu-07' is not identified: alignment_unobservable, "
            "inconsistent_dip - turn the sensor about a horizontal axis too");

  alignment.identified = true;
  alignment.reasons.clear();
  calibration.accepted = false;
  calibration.reasons = {Reason::too_few_samples, Reason::degenerate_geometry};
  problem = imu_frame_problem(calibration, alignment, "cal.json");
  ASSERT_TRUE(problem);
  EXPECT_EQ(problem->code, ImuFrameRefusal::refused_calibration);
  EXPECT_EQ(problem->detail,
            "the calibration of cal.json is refused: too_few_samples, degenerate_geometry");

  calibration.accepted = true;
  EXPECT_FALSE(imu_frame_problem(calibration, alignment, "cal.json"));
  EXPECT_EQ(imu_frame_problem(calibration, std::nullopt, "cal.json")->code,
            ImuFrameRefusal::no_alignment);
}

// A refused calibration is applied in no frame: the sentence names the subject and lists the
// reasons; an accepted one has none. The IMU frame's refusal of a refused calibration is that
// same sentence, so the two frames say it alike.
TEST(RefusedCalibrationProblem, OnlyARefusedCalibrationAndTheSameSentenceInBothFrames) {
  Calibration calibration;
  calibration.accepted = true;
  EXPECT_FALSE(refused_calibration_problem(calibration, "cal.json"));
  calibration.accepted = false;
  calibration.reasons = {Reason::implausible_field, Reason::residual_too_high};
  const auto sentence = refused_calibration_problem(calibration, "device 'imu-07'");
  ASSERT_TRUE(sentence);
  EXPECT_EQ(*sentence,
            "the calibration of device 'imu-07' is refused: implausible_field, residual_too_high");
  Alignment alignment;
  alignment.identified = true;
  const auto imu = imu_frame_problem(calibration, alignment, "device 'imu-07'");
  ASSERT_TRUE(imu);
  EXPECT_EQ(imu->code, ImuFrameRefusal::refused_calibration);
  EXPECT_EQ(imu->detail, *sentence);
}

}  // namespace
}  // namespace magcal
