// codec.cpp — samples BLOB and cursor encodings (see codec.hpp).
#include "codec.hpp"

#include <bit>
#include <charconv>
#include <cstring>

namespace magcal::storage::detail {
namespace {

constexpr size_t kBytesPerValue = 8;
constexpr size_t kBytesPerSample = 3 * kBytesPerValue;
// A cursor is two int64 in decimal and a colon: at most 20 + 1 + 20 characters, base64 of that
// at most 56. Anything longer is not one of ours (and must not cost us work to reject).
constexpr size_t kMaxCursorLength = 64;
// A device cursor is "d:" and an id of at most 256 bytes (storage's id bound): base64 of 258
// bytes is 344 characters.
constexpr size_t kMaxDeviceCursorLength = 344;
constexpr std::string_view kDeviceCursorTag = "d:";

constexpr char kBase64Url[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

void put_le64(char* out, double value) {
  uint64_t bits = std::bit_cast<uint64_t>(value);
  for (size_t i = 0; i < kBytesPerValue; ++i) {
    out[i] = static_cast<char>(bits & 0xffu);
    bits >>= 8;
  }
}

double get_le64(const unsigned char* in) {
  uint64_t bits = 0;
  for (size_t i = kBytesPerValue; i-- > 0;) bits = (bits << 8) | in[i];
  return std::bit_cast<double>(bits);
}

int base64url_value(char c) {
  if (c >= 'A' && c <= 'Z') return c - 'A';
  if (c >= 'a' && c <= 'z') return c - 'a' + 26;
  if (c >= '0' && c <= '9') return c - '0' + 52;
  if (c == '-') return 62;
  if (c == '_') return 63;
  return -1;
}

std::string base64url_encode(std::string_view bytes) {
  std::string out;
  uint32_t buffer = 0;
  int bits = 0;
  for (unsigned char byte : bytes) {
    buffer = (buffer << 8) | byte;
    bits += 8;
    while (bits >= 6) {
      bits -= 6;
      out += kBase64Url[(buffer >> bits) & 0x3fu];
    }
  }
  if (bits > 0) out += kBase64Url[(buffer << (6 - bits)) & 0x3fu];
  return out;
}

std::optional<std::string> base64url_decode(std::string_view text) {
  if (text.size() % 4 == 1) return std::nullopt;  // no byte string encodes to this length
  std::string out;
  uint32_t buffer = 0;
  int bits = 0;
  for (char c : text) {
    const int value = base64url_value(c);
    if (value < 0) return std::nullopt;
    buffer = (buffer << 6) | static_cast<uint32_t>(value);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out += static_cast<char>((buffer >> bits) & 0xffu);
    }
  }
  if ((buffer & ((1u << bits) - 1u)) != 0) return std::nullopt;  // non-canonical trailing bits
  return out;
}

bool parse_int64(std::string_view text, int64_t& value) {
  if (text.empty()) return false;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  return error == std::errc() && end == text.data() + text.size();
}

}  // namespace

std::string encode_samples(const std::vector<Sample>& samples) {
  std::string bytes(samples.size() * kBytesPerSample, '\0');
  char* out = bytes.data();
  for (const Sample& sample : samples) {
    for (double value : sample) {
      put_le64(out, value);
      out += kBytesPerValue;
    }
  }
  return bytes;
}

std::optional<std::vector<Sample>> decode_samples(const void* data, size_t size) {
  if (size % kBytesPerSample != 0) return std::nullopt;
  std::vector<Sample> samples(size / kBytesPerSample);
  const auto* in = static_cast<const unsigned char*>(data);
  for (Sample& sample : samples) {
    for (double& value : sample) {
      value = get_le64(in);
      in += kBytesPerValue;
    }
  }
  return samples;
}

std::string encode_cursor(const CursorPosition& position) {
  return base64url_encode(std::to_string(position.recorded_at_us) + ":" +
                          std::to_string(position.batch_id));
}

std::optional<CursorPosition> decode_cursor(std::string_view cursor) {
  if (cursor.empty() || cursor.size() > kMaxCursorLength) return std::nullopt;
  const std::optional<std::string> text = base64url_decode(cursor);
  if (!text) return std::nullopt;
  const size_t colon = text->find(':');
  if (colon == std::string::npos) return std::nullopt;
  CursorPosition position;
  if (!parse_int64(std::string_view(*text).substr(0, colon), position.recorded_at_us) ||
      !parse_int64(std::string_view(*text).substr(colon + 1), position.batch_id) ||
      position.batch_id <= 0) {
    return std::nullopt;
  }
  // Only the canonical spelling is ours (no "+1", leading zeros, "-0"): re-encode and compare.
  if (encode_cursor(position) != cursor) return std::nullopt;
  return position;
}

std::string encode_device_cursor(std::string_view device_id) {
  return base64url_encode(std::string(kDeviceCursorTag) + std::string(device_id));
}

std::optional<std::string> decode_device_cursor(std::string_view cursor) {
  if (cursor.empty() || cursor.size() > kMaxDeviceCursorLength) return std::nullopt;
  std::optional<std::string> text = base64url_decode(cursor);
  if (!text || !text->starts_with(kDeviceCursorTag) || text->size() == kDeviceCursorTag.size())
    return std::nullopt;
  std::string device_id = text->substr(kDeviceCursorTag.size());
  if (encode_device_cursor(device_id) != cursor) return std::nullopt;
  return device_id;
}

}  // namespace magcal::storage::detail
