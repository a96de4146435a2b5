# kinematch_library(NAME SOURCE...): the library kinematch_NAME, exported as
# kinematch::NAME (an alias of the same name inside the tree), compiled as
# C++17 and included as "core/...", "adapters/..." from the source tree and
# from the installed include/kinematch. Its links are the caller's.
function(kinematch_library name)
  add_library(kinematch_${name} ${ARGN})
  add_library(kinematch::${name} ALIAS kinematch_${name})
  set_target_properties(kinematch_${name} PROPERTIES EXPORT_NAME ${name})
  target_include_directories(kinematch_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${KINEMATCH_INSTALL_INCLUDEDIR}>)
  target_compile_features(kinematch_${name} PUBLIC cxx_std_17)
endfunction()
