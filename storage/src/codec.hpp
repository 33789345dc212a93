// codec.hpp — byte encodings storage owns (internal): the samples BLOB and the history cursor.
//
// Samples: sample_count × (x, y, z) as IEEE-754 binary64, little-endian, 24 bytes per sample.
// The bit pattern is copied, never converted, so -0.0, subnormals, NaN payloads and the extreme
// doubles round-trip exactly.
//
// Cursor: base64url (no padding) of "<recorded_at_us>:<batch_id>", the position of the last
// item of a history page. Device cursor: base64url of "d:<device_id>", the last device of a
// devices() page. Opaque to clients; each decoder rejects anything its encoder did not make
// (a history cursor is no device cursor, and the reverse).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/storage.hpp"

namespace magcal::storage::detail {

std::string encode_samples(const std::vector<Sample>& samples);
// nullopt when `size` is not a multiple of 24 bytes.
std::optional<std::vector<Sample>> decode_samples(const void* data, size_t size);

struct CursorPosition {
  int64_t recorded_at_us = 0;
  int64_t batch_id = 0;
};
std::string encode_cursor(const CursorPosition& position);
std::optional<CursorPosition> decode_cursor(std::string_view cursor);

std::string encode_device_cursor(std::string_view device_id);
// The device id, or nullopt for a cursor encode_device_cursor did not make.
std::optional<std::string> decode_device_cursor(std::string_view cursor);

}  // namespace magcal::storage::detail
