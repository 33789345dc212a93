// target_models.cpp — see target_models.hpp. Each function follows its source line by line.
#include "target_models.hpp"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include <gtest/gtest.h>

namespace magcal::target_models {
namespace {

std::vector<std::string> lines_of(std::string_view text) {
  std::vector<std::string> lines;
  std::string line;
  std::istringstream in{std::string(text)};
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

double parse_number(const std::string& item) {
  char* end = nullptr;
  const double value = std::strtod(item.c_str(), &end);
  EXPECT_TRUE(end != item.c_str() && *end == '\0') << "not a number: '" << item << "'";
  return value;
}

std::vector<std::string> split_any(const std::string& line, std::string_view separators) {
  std::vector<std::string> items;
  std::string item;
  for (char c : line) {
    if (separators.find(c) != std::string_view::npos) {
      if (!item.empty()) items.push_back(item);
      item.clear();
    } else {
      item += c;
    }
  }
  if (!item.empty()) items.push_back(item);
  return items;
}

std::string strip_line_comments(std::string_view text, std::string_view marker) {
  std::string out;
  for (const std::string& line : lines_of(text)) {
    const std::size_t at = line.find(marker);
    out += (at == std::string::npos ? line : line.substr(0, at)) + "\n";
  }
  return out;
}

// All decimal numbers in `text` (optionally signed, 'f'-suffixed).
std::vector<double> numbers_in(std::string_view text) {
  std::vector<double> values;
  std::string token;
  auto flush = [&] {
    if (!token.empty() && token != "-" && token != "+") values.push_back(parse_number(token));
    token.clear();
  };
  for (char c : text) {
    if ((c >= '0' && c <= '9') || c == '.' || ((c == '-' || c == '+') && token.empty()))
      token += c;
    else
      flush();  // 'f', ',', braces, spaces, ';' end a number
  }
  flush();
  return values;
}

}  // namespace

std::map<std::string, double> parse_mission_planner(std::string_view text) {
  std::map<std::string, double> params;
  for (const std::string& line : lines_of(text)) {
    if (line.starts_with("#")) continue;
    const std::vector<std::string> items = split_any(line, " ,\t");
    if (items.size() != 2) continue;
    params[items[0]] = parse_number(items[1]);
  }
  return params;
}

std::optional<std::map<std::string, QgcRow>> parse_qgc(std::string_view text, int vehicle_id) {
  std::map<std::string, QgcRow> rows;
  for (const std::string& line : lines_of(text)) {
    if (line.starts_with("#")) continue;
    std::vector<std::string> fields;
    std::size_t start = 0;
    for (std::size_t tab; (tab = line.find('\t', start)) != std::string::npos; start = tab + 1)
      fields.push_back(line.substr(start, tab - start));
    fields.push_back(line.substr(start));
    if (fields.size() != 5) continue;
    if (std::atoi(fields[0].c_str()) != vehicle_id) return std::nullopt;
    rows[fields[2]] = QgcRow{parse_number(fields[3]), std::atoi(fields[4].c_str())};
  }
  return rows;
}

std::vector<double> parse_c_initialiser(std::string_view text, std::string_view name) {
  const std::string code = strip_line_comments(text, "//");
  const std::size_t at = code.find(std::string(name));
  if (at == std::string::npos) return {};
  const std::size_t open = code.find('{', at);
  int depth = 0;
  std::size_t close = open;
  for (; close < code.size(); ++close) {
    if (code[close] == '{') ++depth;
    if (code[close] == '}' && --depth == 0) break;
  }
  return numbers_in(std::string_view(code).substr(open, close - open));
}

std::vector<double> parse_matlab(std::string_view text, std::string_view name) {
  const std::string code = strip_line_comments(text, "%");
  for (const std::string& line : lines_of(code)) {
    if (!line.starts_with(std::string(name) + " = ")) continue;
    return numbers_in(std::string_view(line).substr(name.size() + 3));
  }
  return {};
}

std::map<std::string, std::string> parse_cli(std::string_view text) {
  std::map<std::string, std::string> values;
  for (const std::string& line : lines_of(text)) {
    if (!line.starts_with("set ")) continue;
    const std::size_t eq = line.find(" = ");
    if (eq == std::string::npos) continue;
    values[line.substr(4, eq - 4)] = line.substr(eq + 3);
  }
  return values;
}

std::optional<Vec3> ardupilot_rotate(int rotation, Vec3 v) {
  double& x = v[0];
  double& y = v[1];
  double& z = v[2];
  double tmp;
  switch (rotation) {
    case 0: return v;  // ROTATION_NONE
    case 2:
      tmp = x;
      x = -y;
      y = tmp;
      return v;  // ROTATION_YAW_90
    case 4:
      x = -x;
      y = -y;
      return v;  // ROTATION_YAW_180
    case 6:
      tmp = x;
      x = y;
      y = -tmp;
      return v;  // ROTATION_YAW_270
    case 8:
      y = -y;
      z = -z;
      return v;  // ROTATION_ROLL_180
    case 10:
      tmp = x;
      x = y;
      y = tmp;
      z = -z;
      return v;  // ROTATION_ROLL_180_YAW_90
    case 12:
      x = -x;
      z = -z;
      return v;  // ROTATION_PITCH_180
    case 14:
      tmp = x;
      x = -y;
      y = -tmp;
      z = -z;
      return v;  // ROTATION_ROLL_180_YAW_270
    case 16:
      tmp = z;
      z = y;
      y = -tmp;
      return v;  // ROTATION_ROLL_90
    case 18:     // ROTATION_ROLL_90_YAW_90
      tmp = z;
      z = y;
      y = -tmp;
      tmp = x;
      x = -y;
      y = tmp;
      return v;
    case 20:
      tmp = z;
      z = -y;
      y = tmp;
      return v;  // ROTATION_ROLL_270
    case 22:     // ROTATION_ROLL_270_YAW_90
      tmp = z;
      z = -y;
      y = tmp;
      tmp = x;
      x = -y;
      y = tmp;
      return v;
    case 24:
      tmp = z;
      z = -x;
      x = tmp;
      return v;  // ROTATION_PITCH_90
    case 25:
      tmp = z;
      z = x;
      x = -tmp;
      return v;  // ROTATION_PITCH_270
    case 26:     // ROTATION_PITCH_180_YAW_90
      z = -z;
      tmp = -x;
      x = -y;
      y = tmp;
      return v;
    case 27:  // ROTATION_PITCH_180_YAW_270
      x = -x;
      z = -z;
      tmp = x;
      x = y;
      y = -tmp;
      return v;
    case 28:  // ROTATION_ROLL_90_PITCH_90
      tmp = z;
      z = y;
      y = -tmp;
      tmp = z;
      z = -x;
      x = tmp;
      return v;
    case 29:  // ROTATION_ROLL_180_PITCH_90
      y = -y;
      z = -z;
      tmp = z;
      z = -x;
      x = tmp;
      return v;
    case 30:  // ROTATION_ROLL_270_PITCH_90
      tmp = z;
      z = -y;
      y = tmp;
      tmp = z;
      z = -x;
      x = tmp;
      return v;
    case 31:  // ROTATION_ROLL_90_PITCH_180
      tmp = z;
      z = y;
      y = -tmp;
      x = -x;
      z = -z;
      return v;
    case 32:  // ROTATION_ROLL_270_PITCH_180
      tmp = z;
      z = -y;
      y = tmp;
      x = -x;
      z = -z;
      return v;
    case 33:  // ROTATION_ROLL_90_PITCH_270
      tmp = z;
      z = y;
      y = -tmp;
      tmp = z;
      z = x;
      x = -tmp;
      return v;
    case 34:  // ROTATION_ROLL_180_PITCH_270
      y = -y;
      z = -z;
      tmp = z;
      z = x;
      x = -tmp;
      return v;
    case 35:  // ROTATION_ROLL_270_PITCH_270
      tmp = z;
      z = -y;
      y = tmp;
      tmp = z;
      z = x;
      x = -tmp;
      return v;
    case 36:  // ROTATION_ROLL_90_PITCH_180_YAW_90
      tmp = z;
      z = y;
      y = -tmp;
      x = -x;
      z = -z;
      tmp = x;
      x = -y;
      y = tmp;
      return v;
    case 37:  // ROTATION_ROLL_90_YAW_270
      tmp = z;
      z = y;
      y = -tmp;
      tmp = x;
      x = y;
      y = -tmp;
      return v;
    default: return std::nullopt;
  }
}

Vec3 ardupilot_correct(const std::map<std::string, double>& params, int instance, Vec3 raw_mG) {
  const std::string n = instance > 1 ? std::to_string(instance) : "";
  auto get = [&](const std::string& name) {
    const auto it = params.find(name);
    EXPECT_NE(it, params.end()) << name << " missing";
    return it == params.end() ? 0.0 : it->second;
  };
  const auto orient = params.find("COMPASS_ORIENT" + n);
  const int rotation = orient == params.end() ? 0 : static_cast<int>(orient->second);
  const std::optional<Vec3> rotated = ardupilot_rotate(rotation, raw_mG);
  EXPECT_TRUE(rotated) << "orientation " << rotation << " is not a right angle";
  Vec3 mag = rotated.value_or(raw_mG);
  const Vec3 ofs{get("COMPASS_OFS" + n + "_X"), get("COMPASS_OFS" + n + "_Y"),
                 get("COMPASS_OFS" + n + "_Z")};
  Vec3 dia{get("COMPASS_DIA" + n + "_X"), get("COMPASS_DIA" + n + "_Y"),
           get("COMPASS_DIA" + n + "_Z")};
  const Vec3 odi{get("COMPASS_ODI" + n + "_X"), get("COMPASS_ODI" + n + "_Y"),
                 get("COMPASS_ODI" + n + "_Z")};
  const double scale = get("COMPASS_SCALE" + n);
  if (dia[0] == 0 && dia[1] == 0 && dia[2] == 0) dia = {1, 1, 1};
  for (int i = 0; i < 3; ++i) mag[i] += ofs[i];
  constexpr double kMaxScale = 1.5;  // COMPASS_MAX_SCALE_FACTOR, CompassCalibrator.h
  if (scale >= 1.0 / kMaxScale && scale <= kMaxScale)
    for (double& c : mag) c *= scale;
  const Mat3 m{{{dia[0], odi[0], odi[1]}, {odi[0], dia[1], odi[2]}, {odi[1], odi[2], dia[2]}}};
  Vec3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r] += m[r][c] * mag[c];
  return out;
}

Mat3 px4_rot_matrix(int rotation) {
  // rot_lookup[] of src/lib/conversion/rotation.h @019b565: {roll, pitch, yaw} in degrees.
  static constexpr int kLookup[48][3] = {
      {0, 0, 0},     {0, 0, 45},    {0, 0, 90},    {0, 0, 135},   {0, 0, 180},   {0, 0, 225},
      {0, 0, 270},   {0, 0, 315},   {180, 0, 0},   {180, 0, 45},  {180, 0, 90},  {180, 0, 135},
      {0, 180, 0},   {180, 0, 225}, {180, 0, 270}, {180, 0, 315}, {90, 0, 0},    {90, 0, 45},
      {90, 0, 90},   {90, 0, 135},  {270, 0, 0},   {270, 0, 45},  {270, 0, 90},  {270, 0, 135},
      {0, 90, 0},    {0, 270, 0},   {0, 180, 90},  {0, 180, 270}, {90, 90, 0},   {180, 90, 0},
      {270, 90, 0},  {90, 180, 0},  {270, 180, 0}, {90, 270, 0},  {180, 270, 0}, {270, 270, 0},
      {90, 180, 90}, {90, 0, 270},  {90, 68, 293}, {0, 315, 0},   {90, 315, 0},  {270, 0, 180},
      {270, 0, 270}, {0, 90, 180},  {0, 9, 180},   {0, 45, 0},    {270, 0, 225}, {270, 0, 315},
  };
  EXPECT_TRUE(rotation >= 0 && rotation < 48) << "ROT " << rotation;
  const int* e = kLookup[std::clamp(rotation, 0, 47)];
  constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
  const double phi = e[0] * kDegToRad, theta = e[1] * kDegToRad, psi = e[2] * kDegToRad;
  // Dcm(const Euler<Type>&), src/lib/matrix/matrix/Dcm.hpp.
  const double cosPhi = std::cos(phi), sinPhi = std::sin(phi);
  const double cosThe = std::cos(theta), sinThe = std::sin(theta);
  const double cosPsi = std::cos(psi), sinPsi = std::sin(psi);
  Mat3 dcm{};
  dcm[0][0] = cosThe * cosPsi;
  dcm[0][1] = -cosPhi * sinPsi + sinPhi * sinThe * cosPsi;
  dcm[0][2] = sinPhi * sinPsi + cosPhi * sinThe * cosPsi;
  dcm[1][0] = cosThe * sinPsi;
  dcm[1][1] = cosPhi * cosPsi + sinPhi * sinThe * sinPsi;
  dcm[1][2] = -sinPhi * cosPsi + cosPhi * sinThe * sinPsi;
  dcm[2][0] = -sinThe;
  dcm[2][1] = sinPhi * cosThe;
  dcm[2][2] = cosPhi * cosThe;
  return dcm;
}

Px4Magnetometer px4_from_params(const std::map<std::string, QgcRow>& params, int instance) {
  const std::string p = "CAL_MAG" + std::to_string(instance) + "_";
  auto vec = [&](const std::string& what, int type) {
    Vec3 v{};
    for (int axis = 0; axis < 3; ++axis) {
      const std::string name = p + static_cast<char>('X' + axis) + what;
      const auto it = params.find(name);
      EXPECT_NE(it, params.end()) << name << " missing";
      if (it == params.end()) continue;
      EXPECT_EQ(it->second.type, type) << name;
      v[axis] = it->second.value;
    }
    return v;
  };
  auto longer_than = [](const Vec3& d, double limit) {
    return d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > limit * limit;
  };
  Px4Magnetometer mag;  // Reset(): zero offset, identity scale
  const auto rot = params.find(p + "ROT");
  if (rot != params.end()) {
    EXPECT_EQ(rot->second.type, 6);
    mag.rotation = px4_rot_matrix(static_cast<int>(rot->second.value));
  }
  const Vec3 offset = vec("OFF", 9);  // set_offset()
  if (longer_than({mag.offset[0] - offset[0], mag.offset[1] - offset[1], mag.offset[2] - offset[2]},
                  0.01))
    mag.offset = offset;
  const Vec3 scale = vec("SCALE", 9);  // set_scale()
  if (longer_than(
          {mag.scale[0][0] - scale[0], mag.scale[1][1] - scale[1], mag.scale[2][2] - scale[2]},
          0.01) &&
      scale[0] > 0 && scale[1] > 0 && scale[2] > 0) {
    mag.scale[0][0] = scale[0];
    mag.scale[1][1] = scale[1];
    mag.scale[2][2] = scale[2];
  }
  const Vec3 odiag = vec("ODIAG", 9);  // set_offdiagonal()
  if (longer_than(
          {mag.scale[0][1] - odiag[0], mag.scale[0][2] - odiag[1], mag.scale[1][2] - odiag[2]},
          0.01)) {
    mag.scale[0][1] = mag.scale[1][0] = odiag[0];
    mag.scale[0][2] = mag.scale[2][0] = odiag[1];
    mag.scale[1][2] = mag.scale[2][1] = odiag[2];
  }
  return mag;
}

Vec3 Px4Magnetometer::correct(const Vec3& data_G) const {
  // _rotation * (_scale * ((data + _power * _power_compensation) - _offset)), power 0.
  const Vec3 d{data_G[0] - offset[0], data_G[1] - offset[1], data_G[2] - offset[2]};
  Vec3 s{}, out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) s[r] += scale[r][c] * d[c];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r] += rotation[r][c] * s[c];
  return out;
}

Vec3 fusion_model_magnetic(const std::vector<double>& m, const std::vector<double>& h,
                           const Vec3& u) {
  EXPECT_EQ(m.size(), 9u);
  EXPECT_EQ(h.size(), 3u);
  if (m.size() != 9 || h.size() != 3) return {};
  // FusionVectorSubtract, then FusionMatrixMultiply with M.xx = m[0], M.xy = m[1], … (row-major).
  const Vec3 v{u[0] - h[0], u[1] - h[1], u[2] - h[2]};
  return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
          m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

Vec3 matlab_calibrate(const std::vector<double>& a, const std::vector<double>& b, const Vec3& d) {
  EXPECT_EQ(a.size(), 9u);
  EXPECT_EQ(b.size(), 3u);
  if (a.size() != 9 || b.size() != 3) return {};
  // Row vector (D − b) times A: C(j) = Σ_k (D(k) − b(k))·A(k, j).
  Vec3 c{};
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) c[j] += (d[k] - b[k]) * a[k * 3 + j];
  return c;
}

Vec3 slimevr_mag(const std::vector<double>& m_b, const std::vector<double>& a, const Vec3& raw) {
  EXPECT_EQ(m_b.size(), 3u);
  EXPECT_EQ(a.size(), 9u);
  if (m_b.size() != 3 || a.size() != 9) return {};
  const double mx = raw[0], my = raw[1], mz = raw[2];
  const Vec3 mxyz{my, mx, -mz};
  double temp[3];
  for (int i = 0; i < 3; i++) temp[i] = (mxyz[i] - m_b[i]);
  return {a[0] * temp[0] + a[1] * temp[1] + a[2] * temp[2],
          a[3] * temp[0] + a[4] * temp[1] + a[5] * temp[2],
          a[6] * temp[0] + a[7] * temp[1] + a[8] * temp[2]};
}

std::array<std::int32_t, 3> inav_mag(const std::array<int, 3>& zero, const std::array<int, 3>& gain,
                                     const std::array<std::int32_t, 3>& raw) {
  std::array<std::int32_t, 3> mag{};
  for (int axis = 0; axis < 3; axis++) mag[axis] = (raw[axis] - zero[axis]) * 1024 / gain[axis];
  return mag;
}

}  // namespace magcal::target_models
