# Redocly CLI configuration for api/openapi.json: `redocly lint api/openapi.json` from the
# repository root, and tests/openapi_lint (ctest openapi_lint), which fails on any error or warning.
extends:
  - recommended
rules:
  # The repository has no licence yet and choosing one is its owners' decision, so the document
  # names none rather than inventing one. Turn this back on together with info.license.
  info-license: off
