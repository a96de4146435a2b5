# kinematch::core: motion model, kinetic intervals, segmentation, index,
# matching. Knows Eigen (public) and Ceres (private, inside KI fitting); never
# files, sockets or log sinks.
add_library(kinematch_core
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
  search.cc
  clip_sketch.cc
  confidence.cc
  hubness.cc
  live_analyzer.cc
  recognizer.cc
  variants.cc
)
add_library(kinematch::core ALIAS kinematch_core)
set_target_properties(kinematch_core PROPERTIES EXPORT_NAME core)
target_include_directories(kinematch_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${KINEMATCH_INSTALL_INCLUDEDIR}>)
target_compile_features(kinematch_core PUBLIC cxx_std_17)
target_link_libraries(kinematch_core
  PUBLIC Eigen3::Eigen
  PRIVATE Ceres::ceres $<BUILD_INTERFACE:kinematch_warnings>)
