// The documents of api_spec/, compiled into the binary at build time (server/CMakeLists.txt):
// the job-config JSON Schema (draft-07) that config_validation checks, and the OpenAPI 3.0
// document served at GET /v1/openapi.json.
#pragma once

#include <string_view>

namespace saltus::server {

std::string_view job_config_schema_text();
std::string_view openapi_text();

}  // namespace saltus::server
