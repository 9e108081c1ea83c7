// A study as data, and the paper's figures and table from that data alone.
//
// ExportStudy (`needlerl export-study`) reads an ablation and its runs from a store (a daemon's,
// opened read-only while it runs) and writes a study directory:
//   report.json   {"ablation": {"job", "name", "spec"}, "prior": {"job", "spec", "result"},
//                  "report": the ablation's report (server/jobs/report.h), "runs": [{"variant",
//                  "seed", "job", "state", "prior_checkpoint", "result"}, ...]}
//   curves/<variant>_seed<S>.csv   one row per evaluation: step, success_rate,
//                  mean_episode_length, mean_return, lift_rate, hold_rate, slip_rate,
//                  val_success_rate, wall_s (the eval/*, val/success_rate and perf/wall_s
//                  metrics; a cell is empty where the run has no such point: hold_rate and
//                  slip_rate in runs before they existed)
//   prior.csv      the prior's evaluations: step, success_rate, val_success_rate,
//                  mean_episode_length
// Every number in report.json and the curves' eval columns is measured on test episodes;
// val_success_rate on validation episodes (learner/seeds.h).
//
// RenderStudyReport (`needlerl report`) reads only such a directory and writes the paper's Fig. 4
// as SVG (fig4a_success.svg: ours, her, her_bc, her_demo, her_demo_bc, the across-seed mean with
// its 95 % band; fig4b_episode_length.svg: the same variants' episode length;
// fig4c_ablation.svg: ours, preload_only, guidance_only, her; fig4d_prior.svg: the prior's test
// and validation success) and table.md: the study table (learner/study.h) beside the paper's
// numbers (learner/variants.h). Variants the study lacks are left out of the figures and marked
// "not run" in the table.
//
// Thread safety: each call owns its state; the store is thread-safe.
#ifndef NEEDLERL_SERVER_STUDY_EXPORT_H_
#define NEEDLERL_SERVER_STUDY_EXPORT_H_

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "base/status.h"
#include "server/store/store.h"

namespace needlerl::server {

// Writes the study directory `out` (created) for ablation `ablation_id`: OK, or an error
// (not_found, not_an_ablation, io_error) whose message names what is wrong.
Status ExportStudy(Store& store, int64_t ablation_id, const std::filesystem::path& out);

// Writes the figures and table.md into `out` (created) from the study directory `study`: OK, or
// an error (io_error, invalid_argument) whose message names the file at fault.
Status RenderStudyReport(const std::filesystem::path& study, const std::filesystem::path& out);

// The columns of a curve file and the metric each comes from ("step" first, not listed).
struct CurveColumn {
  const char* column;
  const char* metric;
};
extern const CurveColumn kRunCurveColumns[8];
extern const CurveColumn kPriorCurveColumns[3];

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_STUDY_EXPORT_H_
