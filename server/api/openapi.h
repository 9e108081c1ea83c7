// The API's OpenAPI 3.1 document: server/api/openapi.json, compiled into the binary at build time
// (server/CMakeLists.txt) and served as GET /api/v1/openapi.json. It is the one description of
// every route, parameter, body and response; tests/server/openapi_test.cc checks that it names
// exactly the routes of Api::Routes(), and the e2e run validates live responses against it.
#ifndef NEEDLERL_SERVER_OPENAPI_H_
#define NEEDLERL_SERVER_OPENAPI_H_

#include <string_view>

namespace needlerl::server {

// The document's text, byte for byte as server/api/openapi.json was when the binary was configured.
std::string_view OpenApiDocument();

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_OPENAPI_H_
