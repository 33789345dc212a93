# api/auth — bearer-token access control (magcal/auth.hpp). No httplib, no SQLite, no Eigen:
# server/ calls authorize() from its pre-routing handler; tests/auth and tests/fuzz use it directly.
# SHA-256 and the constant-time comparison come from OpenSSL's libcrypto (see the header for why).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(magcal_auth src/auth.cpp)
target_include_directories(magcal_auth PUBLIC include)
target_link_libraries(magcal_auth PRIVATE OpenSSL::Crypto)
