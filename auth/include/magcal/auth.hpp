// magcal/auth.hpp — bearer-token access control for magcald (library `magcal_auth`).
//
// How it works
// ------------
// Tokens are configured when the server starts, from a file (--tokens FILE) and/or the environment
// variable MAGCAL_TOKENS. Each token carries one role — read, write or admin — and roles are
// ordered read < write < admin: a token satisfies every requirement up to its own role. Which
// role each route requires is declared once, in api/'s route table (magcal/api/routes.hpp); this
// library only decides whether a presented token meets a given requirement.
//
// Only SHA-256 digests of the tokens are kept in memory; the plain text is dropped as soon as it
// is hashed. A presented token is hashed and compared against *every* configured digest with a
// constant-time comparison (no early exit on the first match or the first differing byte), so the
// time taken says nothing about how close a guess was or which entry matched. Because digests are
// compared, the comparison also runs over a fixed 32 bytes whatever the token's length.
//
// Nothing in this library logs, and no message it returns contains a token or a digest: error
// messages name the file and line, never the secret on it.
//
// SHA-256 comes from OpenSSL's libcrypto (EVP interface) and the comparison from CRYPTO_memcmp:
// libcrypto is already in the process (cpp-httplib is built with CPPHTTPLIB_OPENSSL_SUPPORT), is
// validated far beyond anything we would write, and CRYPTO_memcmp is built so that the compiler
// cannot turn it back into an early-exit memcmp. Test vectors (FIPS 180-2) are in tests/auth.
//
// Token syntax (file and environment)
// -----------------------------------
//   entry  = role ":" secret
//   role   = "read" | "write" | "admin"
//   secret = token | "sha256:" 64 hex digits        (a pre-hashed token: no plain text on disk)
//   token  = 16–512 characters of the RFC 6750 b64token alphabet [A-Za-z0-9-._~+/] then "="*
// File: one entry per line, optionally followed by whitespace and a label (used in log lines
// instead of the token, e.g. "dashboard"); blank lines and lines starting with '#' are ignored.
// Environment: entries separated by ',' or whitespace; labels are "env#1", "env#2", ...
// Example file:
//   # role:token                                  label
//   read:Zm9vYmFyYmF6cXV4cXV1eHh4eHh4eA           dashboard
//   write:sha256:5e884898da28047151d0e56f8dc6292773603d0d6aabbdd62a11ef721d1542d8  capture-rig
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace magcal::auth {

// Access levels, ordered open < read < write < admin. A route requires one (api/'s route table is
// the one place that says which); a token grants one of read, write or admin — never open, which
// only a route can require (it means "no token needed").
enum class Role { open = 0, read = 1, write = 2, admin = 3 };
std::string_view to_string(Role role);  // "open" | "read" | "write" | "admin"
// A token's role in the configuration syntax: "read", "write" or "admin" (exact, lower case);
// nullopt for anything else, "open" included.
std::optional<Role> parse_role(std::string_view text);

// Shortest token accepted: 16 b64token characters carry ≥ 96 bits when drawn at random, far out
// of reach of online guessing; shorter strings are almost always passwords typed by hand.
inline constexpr std::size_t kMinTokenLength = 16;
// Longest token accepted: bounds the work an Authorization header can cause.
inline constexpr std::size_t kMaxTokenLength = 512;

using Digest = std::array<unsigned char, 32>;

// SHA-256 of `data`. Takes any bytes; returns the 32-byte digest; cannot fail (aborts only if
// libcrypto itself is broken, which would make every other digest wrong too).
Digest sha256(std::string_view data);
// Lower-case hex of a digest (64 characters), and back (nullopt unless exactly 64 hex digits).
std::string to_hex(const Digest& digest);
std::optional<Digest> digest_from_hex(std::string_view hex);
// Constant-time equality of two digests (CRYPTO_memcmp).
bool digest_equal(const Digest& a, const Digest& b);

// True iff `token` is a syntactically acceptable bearer token (alphabet and length above).
bool valid_token(std::string_view token);

struct TokenEntry {
  Digest digest;
  Role role = Role::read;
  std::string label;  // from the file, or "file#LINE" / "env#N"; never the token
};

class TokenTable {
 public:
  TokenTable() = default;

  // Parses the file format above. Takes the file's text and a name used in messages.
  // Returns the table, or an error message naming `source` and the line (never the secret).
  static std::variant<TokenTable, std::string> parse_file_text(std::string_view text,
                                                               std::string_view source);
  // Parses the environment format above (MAGCAL_TOKENS).
  static std::variant<TokenTable, std::string> parse_env(std::string_view value);
  // Reads and parses `path`. Fails if the file cannot be read or does not parse. A file that is
  // readable or writable by group/others is accepted but reported in *warning (if non-null).
  static std::variant<TokenTable, std::string> load_file(const std::string& path,
                                                         std::string* warning = nullptr);

  // Adds the other table's entries (e.g. file + environment). Fails on a digest present in both
  // with different roles (ambiguous: which role would apply?).
  std::optional<std::string> merge(const TokenTable& other);

  bool empty() const { return entries_.empty(); }
  std::size_t size() const { return entries_.size(); }

  // The entry whose digest equals sha256(token), or nullptr. Compares against every entry
  // (constant time in the table, not just per comparison).
  const TokenEntry* find(std::string_view token) const;

 private:
  std::optional<std::string> add(std::string_view entry, std::string label, std::string_view where);
  std::vector<TokenEntry> entries_;
};

enum class Decision {
  allow,         // go on
  unauthorized,  // 401: no credentials, malformed header, or unknown token
  forbidden,     // 403: a known token whose role is below the requirement
};

struct AuthResult {
  Decision decision = Decision::unauthorized;
  // Human, safe to send to the client and to log (never contains the token).
  std::string detail;
  // Value for the WWW-Authenticate response header on 401/403 (RFC 6750 §3), else empty.
  std::string www_authenticate;
  // The matched entry's role and label (for the access log), when a token matched.
  std::optional<Role> role;
  std::string label;
};

// The decision for one request.
//   takes    the table (empty = open mode: everything allowed), the raw Authorization header
//            value (empty string when absent) and the role the route requires (open: allowed
//            whatever the header says);
//   returns  allow / unauthorized (401) / forbidden (403) with detail and WWW-Authenticate;
//   never    throws, logs, or echoes the header.
// The scheme "Bearer" is matched case-insensitively (RFC 7235 §2.1), separated from the token by
// one or more spaces. A token outside RFC 6750's b64token alphabet (a control character such as
// NUL, a space inside it) is malformed (401 invalid_request), whatever follows.
AuthResult authorize(const TokenTable& tokens, std::string_view authorization_header,
                     Role required_role);

}  // namespace magcal::auth
