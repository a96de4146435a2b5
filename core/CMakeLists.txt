# kinematch::core: motion model, kinetic intervals, segmentation, index,
# matching. Knows Eigen (public) and Ceres (private, inside KI fitting); never
# files, sockets or log sinks.
kinematch_library(core
  motion.cc
  distance.cc
  features.cc
  kinetic_interval.cc
  reconstruction.cc
  ddtw.cc
  reference_dtw.cc
  gaussian_segmenter.cc
  kmeans_tree.cc
  two_level_matcher.cc
  analysis.cc
  database.cc
  match_lanes.cc
  search.cc
  clip_sketch.cc
  sketch_bound.cc
  confidence.cc
  hubness.cc
  live_analyzer.cc
  recognizer.cc
  variants.cc
)
target_link_libraries(kinematch_core
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE Ceres::ceres $<BUILD_INTERFACE:kinematch_warnings>)
