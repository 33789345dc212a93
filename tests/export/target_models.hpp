// target_models.hpp — each target's OWN formula re-implemented from its source, and a parser for
// each target's file format written from the reader the target uses. The exporter is never used
// here: a test exports, parses the text with these, applies the target's formula to raw samples and
// compares with magcald's calibrated field. Sources cited per function (file @ commit, lines).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/fit.hpp"

namespace magcal::target_models {

// ---- parsers --------------------------------------------------------------------------------

// Mission Planner's ParamFile.loadParamFile (ArduPilot/MissionPlanner
// ExtLibs/Utilities/ParamFile.cs @2f6c1d7, lines 17–39): skip lines starting with '#', split on
// ' ', ',' and '\t' dropping empty items, keep lines of exactly two items, value by double.Parse.
// A value that does not parse is a test failure (Mission Planner throws FormatException).
std::map<std::string, double> parse_mission_planner(std::string_view text);

struct QgcRow {
  double value = 0;
  int type = 0;  // MAV_PARAM_TYPE
};
// QGroundControl's ParameterManager::readParametersFromStream (src/FactSystem/ParameterManager.cc):
// skip lines starting with '#', split on '\t', rows of exactly 5 fields; a row whose vehicle id is
// not `vehicle_id` rejects the whole file (returned as nullopt).
std::optional<std::map<std::string, QgcRow>> parse_qgc(std::string_view text, int vehicle_id);

// The numbers inside the braces that follow `name` in C/C++ source ("name[3][3] = {{1.0f, …}}" or
// "name = {…}"), in order, 'f' suffixes dropped; comments (// to end of line) are skipped first.
std::vector<double> parse_c_initialiser(std::string_view text, std::string_view name);

// MATLAB assignments "name = [a b c; d e f; …];" or "name = v;" outside '%' comments: all numbers
// of the right-hand side, row by row.
std::vector<double> parse_matlab(std::string_view text, std::string_view name);

// Betaflight/INAV CLI lines "set NAME = VALUE" ('#' lines are comments); VALUE as written.
std::map<std::string, std::string> parse_cli(std::string_view text);

// ---- formulas -------------------------------------------------------------------------------

// ArduPilot Vector3<T>::rotate (libraries/AP_Math/vector3.cpp @063394c, from line 29), transcribed
// case by case for the right-angle values; nullopt for any other value.
std::optional<Vec3> ardupilot_rotate(int rotation, Vec3 v);

// ArduPilot AP_Compass_Backend @b9a5c47: rotate_field() with the user orientation (lines 56–68,
// external compass), then correct_field() (lines 86–114): mag += offsets; if
// have_scale_factor() (COMPASS_SCALE within [1/1.5, 1.5], CompassCalibrator.h) mag *= scale;
// mag = M·mag with M = [[DIA_X, ODI_X, ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z, DIA_Z]]
// (DIA all zero → ones). Parameters by name from a parsed .parm; `instance` 1–3 picks the names
// (COMPASS_OFS_X, COMPASS_OFS2_X, …). Missing ORIENT means 0; missing others are test failures.
Vec3 ardupilot_correct(const std::map<std::string, double>& params, int instance, Vec3 raw_mG);

// PX4 calibration::Magnetometer (src/lib/sensor_calibration/Magnetometer.hpp Correct();
// Magnetometer.cpp @3e1c9d7 Reset(), set_offset/set_scale/set_offdiagonal with their
// longerThan(0.01f) rule, set_rotation via get_rot_matrix(): Dcm(Euler(rot_lookup[ROT])) of
// src/lib/conversion/rotation.h @019b565 and src/lib/matrix/matrix/Dcm.hpp). Built from a parsed
// .params for slot `instance` as after boot: Reset() values, then ParametersUpdate(). Without
// CAL_MAGn_ROT the rotation is the identity (an external sensor with ROT 0).
struct Px4Magnetometer {
  Vec3 offset{};
  Mat3 scale{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  Mat3 rotation{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  Vec3 correct(const Vec3& data_G) const;
};
Px4Magnetometer px4_from_params(const std::map<std::string, QgcRow>& params, int instance);
// get_rot_matrix(ROT) for rot_lookup entries 0–47.
Mat3 px4_rot_matrix(int rotation);

// Fusion FusionModelMagnetic (Fusion/FusionModel.h @9bc9229 lines 37–39):
// softIronMatrix·(u − hardIronOffset), FusionMatrix row-major (FusionMath.h).
Vec3 fusion_model_magnetic(const std::vector<double>& soft_iron_row_major,
                           const std::vector<double>& hard_iron, const Vec3& u);

// MATLAB magcal: C = (D − b)·A for one row D (mathworks.com/help/nav/ref/magcal.html).
Vec3 matlab_calibrate(const std::vector<double>& a_rows, const std::vector<double>& b,
                      const Vec3& d);

// SlimeVR-Tracker-ESP MPU9250Sensor::getMPUScaled (src/sensors/mpu9250sensor.cpp @00461f6):
// Mxyz = (my, mx, −mz); temp = Mxyz − M_B; Mxyz = M_Ainv·temp.
Vec3 slimevr_mag(const std::vector<double>& m_b, const std::vector<double>& m_ainv_rows,
                 const Vec3& raw_counts);

// INAV compassUpdate (src/main/sensors/compass.c @005b1ee): int32 magADC from the integer counts,
// magADC = (magADC − magZero)·1024/magGain in integer arithmetic (C division truncates).
std::array<std::int32_t, 3> inav_mag(const std::array<int, 3>& zero, const std::array<int, 3>& gain,
                                     const std::array<std::int32_t, 3>& raw_counts);

}  // namespace magcal::target_models
