// needlerl-contract: writes the generated parts of the API's contract (server/jobs/contract.h) into
// a source tree, or with --check fails when the committed files differ from what it makes.
//   needlerl-contract [--check] SOURCE_DIR
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include "server/jobs/contract.h"

namespace fs = std::filesystem;
using nlohmann::ordered_json;

namespace {

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// The generated files of `source` as they should read: path → text.
needlerl::Result<std::map<fs::path, std::string>> Generate(const fs::path& source) {
  std::map<std::string, ordered_json> docs;
  std::error_code error;
  fs::directory_iterator schemas(source / "schema", error);
  if (error) {
    return needlerl::InvalidArgumentError(
        "SOURCE_DIR: expected a source tree with schema/, got \"" + source.string() + "\" (" +
        error.message() + ")");
  }
  for (const auto& entry : schemas) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("job.", 0) != 0 || entry.path().extension() != ".json") continue;
    ordered_json doc = ordered_json::parse(ReadFile(entry.path()), nullptr, false);
    if (doc.is_discarded()) return needlerl::InternalError(entry.path().string() + ": not JSON");
    docs[name] = std::move(doc);
  }
  if (!docs.count("job.common.schema.json")) {
    return needlerl::InternalError((source / "schema").string() +
                                   ": no job.common.schema.json (is SOURCE_DIR the source tree?)");
  }
  ordered_json& common = docs["job.common.schema.json"];
  common["definitions"]["kind"]["enum"] = needlerl::server::KindEnum();
  common["definitions"]["config"] = needlerl::server::ConfigSchema(needlerl::server::SpecLimits{});
  const fs::path openapi = source / "server" / "api" / "openapi.json";
  needlerl::Result<std::string> spliced = needlerl::server::SpliceComponents(
      ReadFile(openapi), needlerl::server::BundledJobSchemas(docs));
  if (!spliced.ok()) return spliced.status();
  return std::map<fs::path, std::string>{
      {source / "schema" / "job.common.schema.json", common.dump(2) + "\n"}, {openapi, *spliced}};
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  constexpr const char* kUsage = "usage: needlerl-contract [--check] SOURCE_DIR\n";
  if (args.size() == 1 && (args[0] == "--help" || args[0] == "-h")) {
    std::cout << kUsage;
    return 0;
  }
  const bool check = !args.empty() && args[0] == "--check";
  const bool unknown_option = !args.empty() && args.back().rfind("-", 0) == 0;
  if (args.size() != (check ? 2u : 1u) || unknown_option) {
    std::cerr << kUsage;
    return 2;
  }
  const auto files = Generate(args.back());
  if (!files.ok()) {
    std::cerr << "needlerl-contract: " << files.status().ToString() << "\n";
    return 1;
  }
  int stale = 0;
  for (const auto& [path, text] : *files) {
    if (ReadFile(path) == text) continue;
    if (check) {
      std::cerr << path.string() << " is not what needlerl-contract makes from learner/config.cc, "
                << "server/store/job_vocab.h and schema/: run build/release/needlerl-contract "
                << args.back() << "\n";
      ++stale;
    } else {
      std::ofstream(path, std::ios::binary) << text;
      std::cout << "wrote " << path.string() << "\n";
    }
  }
  return stale == 0 ? 0 : 1;
}
