kinematch_test(core_test
  SOURCES
    motion_test.cc
    distance_test.cc
    features_test.cc
    kinetic_interval_test.cc
    reconstruction_test.cc
    ddtw_test.cc
    reference_dtw_test.cc
    gaussian_segmenter_test.cc
    kmeans_tree_test.cc
    two_level_matcher_test.cc
    database_test.cc
    variants_test.cc
    confidence_test.cc
    hubness_test.cc
    recall_test.cc
    recognizer_test.cc
    enum_names_test.cc
    match_lanes_test.cc
  LIBS kinematch::core)

# The live analyser against the batch one on real files (needs the readers).
kinematch_test(core_live_test
  SOURCES live_analyzer_test.cc
  LIBS kinematch::core kinematch::adapters)

# Clip and window matching and the turn channel on real clips.
kinematch_test(core_match_test
  SOURCES match_mode_test.cc clip_sketch_test.cc variants_real_test.cc
          sketch_bound_test.cc search_candidates_test.cc
  LIBS kinematch::core kinematch::adapters)

# The live path's heap allocations, counted by a replaced global operator
# new (its own binary: the replacement applies to the whole program).
kinematch_test(core_alloc_test
  SOURCES allocation_test.cc
  LIBS kinematch::stream kinematch::wire kinematch::adapters kinematch::core)

# Micro-benchmarks of the hot kernels (Google Benchmark; not run by ctest):
# build/bin/kernels_benchmark [--benchmark_filter=...].
if(KINEMATCH_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(kernels_benchmark kernels_benchmark.cc
                 ${PROJECT_SOURCE_DIR}/tests/test_data.cc)
  target_link_libraries(kernels_benchmark PRIVATE kinematch::core
                        kinematch::adapters benchmark::benchmark
                        kinematch_warnings)
  target_include_directories(kernels_benchmark PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(kernels_benchmark PRIVATE
    KINEMATCH_DEFAULT_DATA="${KINEMATCH_DEFAULT_DATA}"
    KINEMATCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    KINEMATCH_BINARY_DIR="${PROJECT_BINARY_DIR}")
endif()
