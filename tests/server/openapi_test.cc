// The OpenAPI document (server/api/openapi.json, served as /api/v1/openapi.json) against the routes
// the daemon registers: every route of Api::Routes() is documented with its method, and every
// documented operation is a route; path parameters, $refs, operation ids and error responses are
// checked for consistency; the served document is the committed file. (The document's validity as
// OpenAPI 3.1 and the live responses of the e2e run are checked with ajv: openapi_check.mjs.)
#include <httplib.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/api/http_api.h"
#include "server/api/openapi.h"
#include "server/store/job_vocab.h"
#include "tests/server/server_fixture.h"

namespace needlerl::server {
namespace {

using nlohmann::json;

const std::vector<std::string> kMethods = {"get",     "put",  "post",  "delete",
                                           "options", "head", "patch", "trace"};

std::string Upper(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
  return text;
}

json Document() { return json::parse(OpenApiDocument()); }

// A local reference ("#/components/...") resolved in `doc`; nullptr when it names nothing.
const json* Resolve(const json& doc, const std::string& ref) {
  if (ref.rfind("#/", 0) != 0) return nullptr;
  const json::json_pointer pointer(ref.substr(1));
  return doc.contains(pointer) ? &doc.at(pointer) : nullptr;
}

// `node` itself, or what its "$ref" names (one level, as OpenAPI's reference objects are used).
const json& Deref(const json& doc, const json& node) {
  if (node.is_object() && node.contains("$ref")) {
    if (const json* target = Resolve(doc, node["$ref"].get<std::string>())) return *target;
  }
  return node;
}

// "METHOD /path" for every operation the document describes.
std::set<std::string> DocumentedOperations(const json& doc) {
  std::set<std::string> out;
  for (const auto& [path, item] : doc.at("paths").items()) {
    for (const std::string& method : kMethods) {
      if (item.contains(method)) out.insert(Upper(method) + " " + path);
    }
  }
  return out;
}

std::set<std::string> RegisteredOperations() {
  std::set<std::string> out;
  for (const Api::RouteName& route : Api::DocumentedRoutes()) {
    out.insert(route.method + " " + route.path);
  }
  return out;
}

std::string Join(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& item : items) out += "\n  " + item;
  return out;
}

TEST(OpenApiTest, IsOpenApi31OfThisServerVersion) {
  const json doc = Document();
  EXPECT_EQ(doc.value("openapi", "").rfind("3.1.", 0), 0u) << doc.value("openapi", "");
  EXPECT_EQ(doc["info"].value("version", ""), kServerVersion)
      << "server/api/openapi.json info.version must be kServerVersion (server/api/http_api.h)";
  ASSERT_TRUE(doc["paths"].is_object());
  EXPECT_TRUE(doc["components"]["schemas"].contains("Error"));
}

TEST(OpenApiTest, EveryRegisteredRouteIsDocumented) {
  const std::set<std::string> documented = DocumentedOperations(Document());
  std::vector<std::string> missing;
  for (const std::string& op : RegisteredOperations()) {
    if (!documented.count(op)) missing.push_back(op);
  }
  EXPECT_TRUE(missing.empty()) << "routes of Api::Routes() that server/api/openapi.json lacks:"
                               << Join(missing);
  // The catch-alls are not operations, yet the routes are there.
  EXPECT_GE(RegisteredOperations().size(), 20u);
}

TEST(OpenApiTest, EveryDocumentedOperationIsARegisteredRoute) {
  const std::set<std::string> registered = RegisteredOperations();
  std::vector<std::string> extra;
  for (const std::string& op : DocumentedOperations(Document())) {
    if (!registered.count(op)) extra.push_back(op);
  }
  EXPECT_TRUE(extra.empty())
      << "operations of server/api/openapi.json with no route in Api::Routes():" << Join(extra);
}

// The path parameters an operation declares (at the path or the operation), by name.
std::set<std::string> PathParameters(const json& doc, const json& item, const json& operation,
                                     std::vector<std::string>* problems, const std::string& op) {
  std::set<std::string> out;
  for (const json* list : {&item, &operation}) {
    const json parameters = list->value("parameters", json::array());
    for (const json& p : parameters) {
      const json& param = Deref(doc, p);
      if (param.value("in", "") != "path") continue;
      out.insert(param.value("name", ""));
      if (!param.value("required", false)) {
        problems->push_back(op + ": path parameter " + param.value("name", "") + " not required");
      }
    }
  }
  return out;
}

TEST(OpenApiTest, PathParametersMatchTheTemplates) {
  const json doc = Document();
  std::vector<std::string> problems;
  static const std::regex kParam(R"(\{([^}]+)\})");
  for (const auto& [path, item] : doc["paths"].items()) {
    std::set<std::string> in_template;
    for (std::sregex_iterator it(path.begin(), path.end(), kParam), end; it != end; ++it) {
      in_template.insert((*it)[1].str());
    }
    for (const std::string& method : kMethods) {
      if (!item.contains(method)) continue;
      const std::string op = Upper(method) + " " + path;
      const std::set<std::string> declared = PathParameters(doc, item, item[method], &problems, op);
      if (declared != in_template) problems.push_back(op + ": path parameters do not match");
    }
  }
  EXPECT_TRUE(problems.empty()) << Join(problems);
}

// Every "$ref" under `node`, with where it is.
void CollectRefs(const json& node, const std::string& at,
                 std::vector<std::pair<std::string, std::string>>* out) {
  if (node.is_object()) {
    for (const auto& [key, value] : node.items()) {
      if (key == "$ref" && value.is_string()) {
        out->emplace_back(at, value.get<std::string>());
      } else {
        CollectRefs(value, at + "/" + key, out);
      }
    }
  } else if (node.is_array()) {
    for (size_t i = 0; i < node.size(); ++i)
      CollectRefs(node[i], at + "/" + std::to_string(i), out);
  }
}

// Self-contained (issue 28): every reference is into the document itself and resolves, so a
// saved copy needs nothing else; the job submission's body is the bundled job schemas.
TEST(OpenApiTest, EveryReferenceIsLocalAndResolves) {
  const json doc = Document();
  std::vector<std::pair<std::string, std::string>> refs;
  CollectRefs(doc, "", &refs);
  std::vector<std::string> broken;
  for (const auto& [at, ref] : refs) {
    if (ref.rfind("#/", 0) != 0) {
      broken.push_back(at + ": " + ref + " (not in this document)");
    } else if (!Resolve(doc, ref)) {
      broken.push_back(at + ": " + ref);
    }
  }
  EXPECT_TRUE(broken.empty()) << "references that name nothing here:" << Join(broken);
  EXPECT_GE(refs.size(), 100u);
  const json& body =
      doc["paths"]["/api/v1/jobs"]["post"]["requestBody"]["content"]["application/json"]["schema"];
  EXPECT_EQ(body, json({{"$ref", "#/components/schemas/JobSpec"}}));
  EXPECT_EQ(doc["components"]["schemas"]["JobSpec"]["oneOf"].size(), kJobKinds.size());
}

TEST(OpenApiTest, OperationIdsAreUniqueAndErrorsHaveTheErrorShape) {
  const json doc = Document();
  const json error_ref = {{"$ref", "#/components/schemas/Error"}};
  std::set<std::string> ids;
  std::vector<std::string> problems;
  for (const auto& [path, item] : doc["paths"].items()) {
    for (const std::string& method : kMethods) {
      if (!item.contains(method)) continue;
      const json& operation = item[method];
      const std::string op = Upper(method) + " " + path;
      if (!ids.insert(operation.value("operationId", "")).second)
        problems.push_back(op + ": operationId missing or repeated");
      if (!operation.contains("responses") || !operation["responses"].contains("default"))
        problems.push_back(op + ": no default (error) response");
      const json responses = operation.value("responses", json::object());
      for (const auto& [status, r] : responses.items()) {
        if (status != "default" && status[0] != '4' && status[0] != '5') continue;
        const json& response = Deref(doc, r);
        const json media =
            response.value("content", json::object()).value("application/json", json());
        const json schema = media.is_object() ? media.value("schema", json()) : json();
        if (schema != error_ref) problems.push_back(op + " " + status + ": not the Error shape");
      }
    }
  }
  EXPECT_TRUE(problems.empty()) << Join(problems);
}

std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

class OpenApiServedTest : public ServerFixture {};

TEST_F(OpenApiServedTest, ServesTheCommittedDocumentWithAnETag) {
  auto res = client_->Get("/api/v1/openapi.json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(res->get_header_value("Content-Type"), "application/json");
  // Byte for byte the file in the tree: a binary configured before an edit would differ.
  const std::string committed = ReadFile(NEEDLERL_OPENAPI_FILE);
  ASSERT_FALSE(committed.empty());
  EXPECT_TRUE(res->body == committed) << "the served document is not server/api/openapi.json; "
                                         "re-run the configure step";
  const std::string etag = res->get_header_value("ETag");
  ASSERT_FALSE(etag.empty());
  auto again = client_->Get("/api/v1/openapi.json", {{"If-None-Match", etag}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 304);
  EXPECT_TRUE(again->body.empty());
}

TEST_F(OpenApiServedTest, NeedsTheTokenLikeEveryApiRoute) {
  httplib::Client anonymous("127.0.0.1", port_);
  auto res = anonymous.Get("/api/v1/openapi.json");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 401);
  EXPECT_EQ(json::parse(res->body)["error"]["code"], "unauthorized");
}

}  // namespace
}  // namespace needlerl::server
