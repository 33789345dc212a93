// auth.cpp — token table, constant-time lookup and the authorize() decision (see auth.hpp).
#include "magcal/auth.hpp"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <sys/stat.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

namespace magcal::auth {
namespace {

constexpr std::string_view kBearerScheme = "bearer";
constexpr std::string_view kHashedPrefix = "sha256:";
constexpr std::string_view kRealm = "Bearer realm=\"magcald\"";
// Largest token file read: a few thousand entries; anything bigger is a mistake (wrong file).
constexpr std::size_t kMaxTokenFileBytes = 1 << 20;

bool is_b64token_char(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' ||
         c == '.' || c == '_' || c == '~' || c == '+' || c == '/';
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    char x = a[i], y = b[i];
    if (x >= 'A' && x <= 'Z') x = static_cast<char>(x - 'A' + 'a');
    if (y >= 'A' && y <= 'Z') y = static_cast<char>(y - 'A' + 'a');
    if (x != y) return false;
  }
  return true;
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

AuthResult deny(Decision decision, std::string detail, std::string_view error_code) {
  AuthResult result;
  result.decision = decision;
  result.detail = std::move(detail);
  result.www_authenticate = std::string(kRealm);
  if (!error_code.empty()) result.www_authenticate += ", error=\"" + std::string(error_code) + "\"";
  return result;
}

}  // namespace

std::string_view to_string(Role role) {
  switch (role) {
    case Role::open: return "open";
    case Role::read: return "read";
    case Role::write: return "write";
    case Role::admin: return "admin";
  }
  return "admin";
}

std::optional<Role> parse_role(std::string_view text) {
  if (text == "read") return Role::read;
  if (text == "write") return Role::write;
  if (text == "admin") return Role::admin;
  return std::nullopt;
}

Digest sha256(std::string_view data) {
  Digest out{};
  unsigned int length = 0;
  if (EVP_Digest(data.data(), data.size(), out.data(), &length, EVP_sha256(), nullptr) != 1 ||
      length != out.size()) {
    std::abort();  // libcrypto cannot hash: nothing about access control can be trusted
  }
  return out;
}

std::string to_hex(const Digest& digest) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(digest.size() * 2);
  for (unsigned char byte : digest) {
    out.push_back(kDigits[byte >> 4]);
    out.push_back(kDigits[byte & 0x0f]);
  }
  return out;
}

std::optional<Digest> digest_from_hex(std::string_view hex) {
  Digest out{};
  if (hex.size() != out.size() * 2) return std::nullopt;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const int hi = hex_value(hex[2 * i]);
    const int lo = hex_value(hex[2 * i + 1]);
    if (hi < 0 || lo < 0) return std::nullopt;
    out[i] = static_cast<unsigned char>(hi * 16 + lo);
  }
  return out;
}

bool digest_equal(const Digest& a, const Digest& b) {
  return CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

namespace {

// RFC 6750's b64token: 1*( ALPHA / DIGIT / "-" / "." / "_" / "~" / "+" / "/" ) *"=". Control
// characters (a NUL byte included) and spaces are outside it.
bool is_b64token(std::string_view token) {
  std::size_t end = token.size();
  while (end > 0 && token[end - 1] == '=') --end;  // b64token allows trailing '=' padding
  if (end == 0) return false;
  for (std::size_t i = 0; i < end; ++i) {
    if (!is_b64token_char(token[i])) return false;
  }
  return true;
}

}  // namespace

bool valid_token(std::string_view token) {
  if (token.size() < kMinTokenLength || token.size() > kMaxTokenLength) return false;
  return is_b64token(token);
}

std::optional<std::string> TokenTable::add(std::string_view entry, std::string label,
                                           std::string_view where) {
  const auto colon = entry.find(':');
  if (colon == std::string_view::npos) {
    return std::string(where) + ": expected role:token";
  }
  const auto role = parse_role(entry.substr(0, colon));
  if (!role) return std::string(where) + ": unknown role (expected read, write or admin)";
  const std::string_view secret = entry.substr(colon + 1);

  TokenEntry parsed;
  parsed.role = *role;
  parsed.label = std::move(label);
  if (secret.substr(0, kHashedPrefix.size()) == kHashedPrefix) {
    const auto digest = digest_from_hex(secret.substr(kHashedPrefix.size()));
    if (!digest) return std::string(where) + ": sha256: must be followed by 64 hex digits";
    parsed.digest = *digest;
  } else {
    if (!valid_token(secret)) {
      return std::string(where) + ": token must be " + std::to_string(kMinTokenLength) + "–" +
             std::to_string(kMaxTokenLength) +
             " characters of [A-Za-z0-9-._~+/] (then '=' padding)";
    }
    parsed.digest = sha256(secret);
  }
  for (const TokenEntry& existing : entries_) {
    if (digest_equal(existing.digest, parsed.digest)) {
      return std::string(where) + ": the same token is configured twice";
    }
  }
  entries_.push_back(std::move(parsed));
  return std::nullopt;
}

std::variant<TokenTable, std::string> TokenTable::parse_file_text(std::string_view text,
                                                                  std::string_view source) {
  TokenTable table;
  std::size_t line_number = 0;
  while (!text.empty()) {
    const auto newline = text.find('\n');
    std::string_view line = text.substr(0, newline);
    text = newline == std::string_view::npos ? std::string_view{} : text.substr(newline + 1);
    ++line_number;
    line = trim(line);
    if (line.empty() || line.front() == '#') continue;

    std::size_t split = 0;
    while (split < line.size() && !is_space(line[split])) ++split;
    const std::string_view entry = line.substr(0, split);
    std::string label(trim(line.substr(split)));
    if (label.empty()) label = "file#" + std::to_string(line_number);
    const std::string where = std::string(source) + ":" + std::to_string(line_number);
    if (auto error = table.add(entry, std::move(label), where)) return *error;
  }
  return table;
}

std::variant<TokenTable, std::string> TokenTable::parse_env(std::string_view value) {
  TokenTable table;
  std::size_t index = 0;
  std::size_t pos = 0;
  while (pos < value.size()) {
    if (is_space(value[pos]) || value[pos] == ',') {
      ++pos;
      continue;
    }
    std::size_t end = pos;
    while (end < value.size() && !is_space(value[end]) && value[end] != ',') ++end;
    ++index;
    const std::string where = "MAGCAL_TOKENS entry " + std::to_string(index);
    if (auto error =
            table.add(value.substr(pos, end - pos), "env#" + std::to_string(index), where)) {
      return *error;
    }
    pos = end;
  }
  return table;
}

std::variant<TokenTable, std::string> TokenTable::load_file(const std::string& path,
                                                            std::string* warning) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "cannot read token file " + path;
  std::string text;
  text.resize(kMaxTokenFileBytes + 1);
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.size() > kMaxTokenFileBytes) return "token file " + path + " is larger than 1 MiB";
  if (in.bad()) return "cannot read token file " + path;

  struct stat info {};
  if (warning != nullptr && ::stat(path.c_str(), &info) == 0 && (info.st_mode & 077) != 0) {
    *warning = "token file " + path + " is accessible by group/others; chmod 600 it";
  }
  return parse_file_text(text, path);
}

std::optional<std::string> TokenTable::merge(const TokenTable& other) {
  for (const TokenEntry& entry : other.entries_) {
    for (const TokenEntry& existing : entries_) {
      if (digest_equal(existing.digest, entry.digest)) {
        return "token " + entry.label + " is configured twice (file and environment)";
      }
    }
    entries_.push_back(entry);
  }
  return std::nullopt;
}

const TokenEntry* TokenTable::find(std::string_view token) const {
  const Digest presented = sha256(token);
  const TokenEntry* match = nullptr;
  // No early exit: every entry is compared whether or not one matched already.
  for (const TokenEntry& entry : entries_) {
    const bool equal = digest_equal(entry.digest, presented);
    match = equal ? &entry : match;
  }
  return match;
}

AuthResult authorize(const TokenTable& tokens, std::string_view authorization_header,
                     Role required_role) {
  if (tokens.empty() || required_role == Role::open) {
    AuthResult open;
    open.decision = Decision::allow;
    return open;
  }
  const std::string_view header = trim(authorization_header);
  if (header.empty()) {
    return deny(Decision::unauthorized, "this route needs a bearer token (Authorization: Bearer …)",
                "");
  }
  std::size_t scheme_end = 0;
  while (scheme_end < header.size() && header[scheme_end] != ' ') ++scheme_end;
  if (!iequals(header.substr(0, scheme_end), kBearerScheme)) {
    return deny(Decision::unauthorized, "only the Bearer authorization scheme is supported",
                "invalid_request");
  }
  const std::string_view token = trim(header.substr(scheme_end));
  // The whole header value is judged: a NUL byte or another control character in it is refused,
  // never taken for the end of the token.
  if (token.size() > kMaxTokenLength || !is_b64token(token)) {
    return deny(Decision::unauthorized, "malformed bearer token", "invalid_request");
  }
  const TokenEntry* entry = tokens.find(token);
  if (entry == nullptr) {
    return deny(Decision::unauthorized, "unknown bearer token", "invalid_token");
  }
  if (static_cast<int>(entry->role) < static_cast<int>(required_role)) {
    AuthResult result = deny(Decision::forbidden,
                             "this route needs the " + std::string(to_string(required_role)) +
                                 " role; the token has " + std::string(to_string(entry->role)),
                             "insufficient_scope");
    result.role = entry->role;
    result.label = entry->label;
    return result;
  }
  AuthResult result;
  result.decision = Decision::allow;
  result.role = entry->role;
  result.label = entry->label;
  return result;
}

}  // namespace magcal::auth
