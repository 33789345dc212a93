# auth/ — bearer-token access control (magcal/auth.hpp, namespace magcal::auth): the token table,
# its file and environment syntax, and the authorize() decision. No httplib, no SQLite, no Eigen.
# api/ checks each route's declared role with it (api/access.hpp); server/ loads the tokens.
# SHA-256 and the constant-time comparison come from OpenSSL's libcrypto (see the header for why).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(magcal_auth src/auth.cpp)
target_include_directories(magcal_auth PUBLIC include)
target_link_libraries(magcal_auth PRIVATE OpenSSL::Crypto)
