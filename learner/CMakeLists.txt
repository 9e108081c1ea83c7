# learner: TD3 + HER on Eigen, the prior and the transfer (see ../shared/design/learner.md).
# Until sim/env.cc (sim::Env) is in the tree, the needle tasks are replaced by a stub that
# reports them unavailable, so the rest of the learner builds and tests on the toy task.
if(EXISTS ${PROJECT_SOURCE_DIR}/sim/env.cc)
  set(NEEDLERL_LEARNER_NEEDLE_TASK needle_task.cc)
else()
  set(NEEDLERL_LEARNER_NEEDLE_TASK needle_task_unavailable.cc)
endif()
add_library(needlerl_learner
  bench.cc
  checkpoint.cc
  config.cc
  job.cc
  ${NEEDLERL_LEARNER_NEEDLE_TASK}
  replay.cc
  td3.cc
  toy_task.cc
  trainer.cc
  trainer_checkpoint.cc
  version.cc
)
target_include_directories(needlerl_learner PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(needlerl_learner PUBLIC needlerl_sim Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
