// `needlerl export-study` and `needlerl report`: the study artifact's two subcommands over
// study_export.h (ExportStudy, RenderStudyReport), each a message on stderr and an exit code
// (base/exit_codes.h) for what went wrong.
#include <filesystem>
#include <iostream>
#include <system_error>

#include "base/exit_codes.h"
#include "server/cli/commands.h"
#include "server/common/data_paths.h"
#include "server/common/install_paths.h"
#include "server/store/store.h"
#include "server/study/study_export.h"

namespace needlerl::server {

namespace fs = std::filesystem;

int ExportStudyCommand(const ExportStudyOptions& options) {
  const fs::path data = options.data_dir.empty() ? DefaultDataDir() : options.data_dir;
  const fs::path db = data_paths::Database(data);
  std::error_code ec;
  if (!fs::exists(db, ec)) {
    std::cerr << "needlerl export-study: --data " << data.string() << ": no needlerl.db there\n";
    return exit_code::kNotFound;
  }
  try {
    Store store(db.string(), OpenMode::kReadOnly);
    if (Status error = ExportStudy(store, options.job_id, options.out_dir); !error.ok()) {
      std::cerr << "needlerl export-study: " << error.message() << "\n";
      return ExitCodeFor(error.code());
    }
  } catch (const std::exception& e) {
    std::cerr << "needlerl export-study: " << e.what() << "\n";
    return exit_code::kConfig;
  }
  std::cout << "wrote " << options.out_dir << "/report.json, curves/ and prior.csv\n";
  return 0;
}

int StudyReportCommand(const StudyReportOptions& options) {
  if (Status error = RenderStudyReport(options.study_dir, options.out_dir); !error.ok()) {
    std::cerr << "needlerl report: " << error.message() << "\n";
    return ExitCodeFor(error.code());
  }
  std::cout << "wrote " << options.out_dir << "/fig4a_success.svg, fig4b_episode_length.svg, "
            << "fig4c_ablation.svg, fig4d_prior.svg and table.md\n";
  return 0;
}

}  // namespace needlerl::server
