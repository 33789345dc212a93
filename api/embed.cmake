# Writes INPUT (a text file) into OUTPUT as a C++ string constant magcal::api::openapi_document().
file(READ ${INPUT} content HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "'\\\\x\\1'," bytes "${content}")
file(WRITE ${OUTPUT}
  "// Generated from api/openapi.json by api/embed.cmake — do not edit.\n"
  "#include <string_view>\n"
  "namespace magcal::api {\n"
  "namespace { constexpr char kDocument[] = {${bytes} '\\0'}; }\n"
  "std::string_view openapi_document() { return {kDocument, sizeof kDocument - 1}; }\n"
  "}  // namespace magcal::api\n")
