// render.hpp — what export_calibration() hands each target's renderer, and the renderers.
//
// export.cpp validates the options and the calibration, converts offset and F into the target's
// unit and checks the alignment; a renderer only writes its format (and refuses what its format
// cannot hold: a rotation it has no enum for, a count that overflows its field). One file per
// target, each opening with the target's formula quoted from its own source.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "magcal/export.hpp"

namespace magcal::exporting {

// The calibration in the target's unit: target_out = scale·A·(raw − b) = A·(raw_t − offset) with
// raw_t = scale·raw. A is dimensionless, so only the offset and F are converted.
struct Prepared {
  Vec3 offset{};       // b, target unit
  Mat3 soft_iron{};    // A (symmetric, det 1 as the engine produces it)
  double field = 0.0;  // F, target unit
  std::string unit;    // target unit label: "mG", "G", "counts", or the calibration's wire name
  std::optional<Mat3> alignment;  // R: calibrated magnetometer frame → accelerometer frame
};

struct RenderInput {
  const Prepared& calibration;
  const ExportOptions& options;
  int instance = 0;                // the target's compass slot (ArduPilot/PX4), else 0
  std::string stem;                // file-name stem from the device id
  std::vector<std::string> notes;  // notes made before rendering (e.g. an unused option)
};

using Rendered = ExportResult;

// Each renderer takes a validated RenderInput (options checked, calibration finite and symmetric,
// alignment orthonormal, units converted) and returns the file, or an ExportError for what its
// format cannot hold (alignment_not_representable, value_out_of_range). None throws but
// std::bad_alloc.
Rendered render_ardupilot(const RenderInput& input);
Rendered render_px4(const RenderInput& input);
Rendered render_fusion(const RenderInput& input);
Rendered render_matlab(const RenderInput& input);
Rendered render_slimevr(const RenderInput& input);
Rendered render_betaflight(const RenderInput& input);
Rendered render_inav(const RenderInput& input);
Rendered render_json(const RenderInput& input);

// The matrix a full-matrix target applies after subtracting the offset: R·A, or A.
Mat3 aligned_matrix(const Prepared& calibration);

// Plain-word size of the soft iron a target drops: "largest |A − I| entry 0.082".
std::string soft_iron_size(const Mat3& soft_iron);
// True when A is the identity (the offset model): nothing is lost by dropping it.
bool is_identity(const Mat3& soft_iron);

// Rounds `value` to the nearest integer if it fits [lo, hi]; nullopt otherwise (or non-finite).
std::optional<long> rounded_within(double value, long lo, long hi);

}  // namespace magcal::exporting
