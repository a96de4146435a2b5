kinematch_test(core_test
  SOURCES
    motion_test.cc
    features_test.cc
    kinetic_interval_test.cc
    reconstruction_test.cc
    ddtw_test.cc
    gaussian_segmenter_test.cc
    kmeans_tree_test.cc
    two_level_matcher_test.cc
    database_test.cc
    variants_test.cc
  LIBS kinematch::core)

# The live analyser against the batch one on real files (needs the readers).
kinematch_test(core_live_test
  SOURCES live_analyzer_test.cc
  LIBS kinematch::core kinematch::adapters)
