# server/study: the study artifact: an ablation exported as a directory, and the paper's figures and table
# from that directory alone.

add_library(needlerl_server_study STATIC
  study_export.cc
  study_report.cc
  svg_plot.cc
)
target_link_libraries(needlerl_server_study
  PUBLIC needlerl_learner)
