// Unit tests of magcal_auth. The SHA-256 vectors are the FIPS 180-2 / NIST CAVP examples, i.e.
// independent of our code; the decision tests follow the access contract (missing/unknown → 401,
// insufficient role → 403) and RFC 6750 §3 for the WWW-Authenticate error codes.
#include "magcal/auth.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

using namespace magcal::auth;

namespace {

const std::string kReadToken = "read-token-0123456789abcdef";
const std::string kWriteToken = "write-token-0123456789abcdef";
const std::string kAdminToken = "admin.token_0123456789~+/==";

TokenTable three_roles() {
  auto parsed =
      TokenTable::parse_file_text("read:" + kReadToken + " dashboard\n" + "write:" + kWriteToken +
                                      "\n" + "admin:" + kAdminToken + "\n",
                                  "tokens");
  EXPECT_TRUE(std::holds_alternative<TokenTable>(parsed));
  return std::get<TokenTable>(parsed);
}

std::string error_of(const std::variant<TokenTable, std::string>& parsed) {
  return std::holds_alternative<std::string>(parsed) ? std::get<std::string>(parsed) : "";
}

}  // namespace

TEST(Sha256, Fips180Vectors) {
  EXPECT_EQ(to_hex(sha256("")), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(to_hex(sha256("abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(to_hex(sha256("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(to_hex(sha256(std::string(1000000, 'a'))),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, HexRoundTripAndRejects) {
  const Digest d = sha256("abc");
  ASSERT_TRUE(digest_from_hex(to_hex(d)).has_value());
  EXPECT_TRUE(digest_equal(*digest_from_hex(to_hex(d)), d));
  EXPECT_TRUE(digest_from_hex("BA7816BF8F01CFEA414140DE5DAE2223B00361A396177A9CB410FF61F20015AD"));
  EXPECT_FALSE(digest_from_hex("abc"));
  EXPECT_FALSE(digest_from_hex(std::string(63, 'a') + "g"));
  Digest other = d;
  other[31] ^= 1;
  EXPECT_FALSE(digest_equal(d, other));
}

TEST(Roles, NamesRoundTrip) {
  for (Role r : {Role::read, Role::write, Role::admin}) EXPECT_EQ(parse_role(to_string(r)), r);
  EXPECT_FALSE(parse_role("Admin"));
  EXPECT_FALSE(parse_role(""));
}

TEST(Tokens, SyntaxBounds) {
  EXPECT_TRUE(valid_token(std::string(kMinTokenLength, 'a')));
  EXPECT_FALSE(valid_token(std::string(kMinTokenLength - 1, 'a')));
  EXPECT_TRUE(valid_token(std::string(kMaxTokenLength, 'a')));
  EXPECT_FALSE(valid_token(std::string(kMaxTokenLength + 1, 'a')));
  EXPECT_TRUE(valid_token("abcdefghijklmnop=="));
  EXPECT_FALSE(valid_token("abcdefgh=ijklmnop"));  // '=' only as trailing padding
  EXPECT_FALSE(valid_token("abcdefgh ijklmnop"));
  EXPECT_FALSE(valid_token("abcdefgh,ijklmnop"));
  EXPECT_FALSE(valid_token("abcdefgh\"ijklmnop"));
  EXPECT_FALSE(valid_token(std::string(20, '=')));
}

TEST(TokenFile, ParsesCommentsLabelsAndHashedEntries) {
  const std::string hashed = to_hex(sha256("hashed-token-0123456789"));
  auto parsed =
      TokenTable::parse_file_text("# comment\n\n  read:" + kReadToken + "   dashboard screen\r\n" +
                                      "write:sha256:" + hashed + "\n",
                                  "f");
  ASSERT_EQ(error_of(parsed), "");
  const TokenTable& table = std::get<TokenTable>(parsed);
  EXPECT_EQ(table.size(), 2u);
  const TokenEntry* read = table.find(kReadToken);
  ASSERT_NE(read, nullptr);
  EXPECT_EQ(read->role, Role::read);
  EXPECT_EQ(read->label, "dashboard screen");
  const TokenEntry* write = table.find("hashed-token-0123456789");
  ASSERT_NE(write, nullptr);
  EXPECT_EQ(write->role, Role::write);
  EXPECT_EQ(write->label, "file#4");                   // line 1 comment, 2 blank, 3 read, 4 write
  EXPECT_EQ(table.find("sha256:" + hashed), nullptr);  // the digest itself is not a token
  EXPECT_EQ(table.find(kReadToken + "x"), nullptr);
}

TEST(TokenFile, ErrorsNameTheLineButNeverTheSecret) {
  const std::string secret = "short-secret";  // below kMinTokenLength
  std::string error = error_of(TokenTable::parse_file_text("# x\nread:" + secret + "\n", "tok"));
  EXPECT_NE(error.find("tok:2"), std::string::npos) << error;
  EXPECT_EQ(error.find(secret), std::string::npos) << error;

  error = error_of(TokenTable::parse_file_text("owner:" + kReadToken + "\n", "tok"));
  EXPECT_NE(error.find("unknown role"), std::string::npos);
  EXPECT_EQ(error.find(kReadToken), std::string::npos) << error;

  EXPECT_NE(error_of(TokenTable::parse_file_text(kReadToken + "\n", "tok")), "");
  EXPECT_NE(error_of(TokenTable::parse_file_text("read:sha256:abcd\n", "tok")), "");
  EXPECT_NE(
      error_of(TokenTable::parse_file_text("read:" + kReadToken + "\nadmin:" + kReadToken, "tok")),
      "");  // one token, two roles: ambiguous
}

TEST(TokenEnv, CommaOrSpaceSeparated) {
  auto parsed = TokenTable::parse_env(" read:" + kReadToken + ",admin:" + kAdminToken + "\n");
  ASSERT_EQ(error_of(parsed), "");
  const TokenTable& table = std::get<TokenTable>(parsed);
  EXPECT_EQ(table.size(), 2u);
  ASSERT_NE(table.find(kAdminToken), nullptr);
  EXPECT_EQ(table.find(kAdminToken)->label, "env#2");
  EXPECT_TRUE(std::get<TokenTable>(TokenTable::parse_env("")).empty());
  const std::string error = error_of(TokenTable::parse_env("read:tooshort"));
  EXPECT_NE(error.find("MAGCAL_TOKENS entry 1"), std::string::npos);
  EXPECT_EQ(error.find("tooshort"), std::string::npos);
}

TEST(TokenTableMerge, RejectsTheSameTokenTwice) {
  TokenTable a = std::get<TokenTable>(TokenTable::parse_env("read:" + kReadToken));
  TokenTable b = std::get<TokenTable>(TokenTable::parse_env("write:" + kWriteToken));
  EXPECT_FALSE(a.merge(b).has_value());
  EXPECT_EQ(a.size(), 2u);
  EXPECT_TRUE(a.merge(b).has_value());
}

TEST(TokenFile, LoadWarnsAboutLoosePermissions) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("magcal_auth_test_" + std::to_string(::getpid()) + ".tokens");
  {
    std::ofstream out(path);
    out << "admin:" << kAdminToken << "\n";
  }
  ::chmod(path.c_str(), 0644);
  std::string warning;
  auto loaded = TokenTable::load_file(path.string(), &warning);
  ASSERT_EQ(error_of(loaded), "");
  EXPECT_NE(warning.find("chmod 600"), std::string::npos);
  ::chmod(path.c_str(), 0600);
  warning.clear();
  loaded = TokenTable::load_file(path.string(), &warning);
  ASSERT_EQ(error_of(loaded), "");
  EXPECT_EQ(warning, "");
  std::filesystem::remove(path);
  EXPECT_NE(error_of(TokenTable::load_file(path.string())), "");
}

TEST(Authorize, OpenModeAllowsEverything) {
  const TokenTable none;
  EXPECT_EQ(authorize(none, "", Role::admin).decision, Decision::allow);
  EXPECT_EQ(authorize(none, "Bearer nonsense", Role::admin).decision, Decision::allow);
}

TEST(Authorize, MissingMalformedAndUnknownAre401) {
  const TokenTable table = three_roles();
  AuthResult r = authorize(table, "", Role::read);
  EXPECT_EQ(r.decision, Decision::unauthorized);
  EXPECT_EQ(r.www_authenticate, "Bearer realm=\"magcald\"");  // no error code without credentials

  r = authorize(table, "Basic " + kReadToken, Role::read);
  EXPECT_EQ(r.decision, Decision::unauthorized);
  EXPECT_NE(r.www_authenticate.find("invalid_request"), std::string::npos);

  r = authorize(table, "Bearer", Role::read);
  EXPECT_EQ(r.decision, Decision::unauthorized);
  r = authorize(table, "Bearer " + std::string(kMaxTokenLength + 1, 'a'), Role::read);
  EXPECT_EQ(r.decision, Decision::unauthorized);

  r = authorize(table, "Bearer " + kReadToken + "0", Role::read);
  EXPECT_EQ(r.decision, Decision::unauthorized);
  EXPECT_NE(r.www_authenticate.find("invalid_token"), std::string::npos);
  EXPECT_EQ(r.detail.find(kReadToken), std::string::npos);
  EXPECT_FALSE(r.role.has_value());

  // A control character is malformed, never the end of the token.
  for (const std::string& tail :
       {std::string("\0junk", 5), std::string("\x01"), std::string("\t0")}) {
    r = authorize(table, "Bearer " + kReadToken + tail, Role::read);
    EXPECT_EQ(r.decision, Decision::unauthorized);
    EXPECT_NE(r.www_authenticate.find("invalid_request"), std::string::npos);
  }
}

TEST(Authorize, RolesAreOrdered) {
  const TokenTable table = three_roles();
  const std::string read = "Bearer " + kReadToken, write = "Bearer " + kWriteToken,
                    admin = "Bearer " + kAdminToken;
  EXPECT_EQ(authorize(table, read, Role::read).decision, Decision::allow);
  EXPECT_EQ(authorize(table, read, Role::write).decision, Decision::forbidden);
  EXPECT_EQ(authorize(table, read, Role::admin).decision, Decision::forbidden);
  EXPECT_EQ(authorize(table, write, Role::read).decision, Decision::allow);
  EXPECT_EQ(authorize(table, write, Role::write).decision, Decision::allow);
  EXPECT_EQ(authorize(table, write, Role::admin).decision, Decision::forbidden);
  for (Role r : {Role::read, Role::write, Role::admin}) {
    EXPECT_EQ(authorize(table, admin, r).decision, Decision::allow);
  }
  const AuthResult denied = authorize(table, read, Role::write);
  EXPECT_NE(denied.www_authenticate.find("insufficient_scope"), std::string::npos);
  EXPECT_EQ(denied.detail.find(kReadToken), std::string::npos);
  EXPECT_EQ(denied.label, "dashboard");
  const AuthResult allowed = authorize(table, write, Role::write);
  EXPECT_EQ(allowed.role, Role::write);
  EXPECT_EQ(allowed.label, "file#2");
}

TEST(Authorize, SchemeIsCaseInsensitiveAndSpacesTolerated) {
  const TokenTable table = three_roles();
  EXPECT_EQ(authorize(table, "bearer " + kReadToken, Role::read).decision, Decision::allow);
  EXPECT_EQ(authorize(table, "BEARER   " + kReadToken + " ", Role::read).decision, Decision::allow);
  EXPECT_EQ(authorize(table, "Bearer" + kReadToken, Role::read).decision, Decision::unauthorized);
}

TEST(Authorize, OpenRequirementNeedsNoToken) {
  const TokenTable table = three_roles();
  EXPECT_EQ(authorize(table, "", Role::open).decision, Decision::allow);
  EXPECT_EQ(authorize(table, "Bearer unknown-token-0000000", Role::open).decision, Decision::allow);
  EXPECT_FALSE(parse_role("open"));  // a token cannot be configured with it
}
