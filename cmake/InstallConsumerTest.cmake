# ctest install_consumer: installs this build into a fresh prefix, then
# configures, builds and runs examples/consumer against it with
# find_package(kinematch) (and once more with pkg-config's flags), and checks
# that the consumer ranks exactly as the installed `kinematch query` does:
# each indexes the same real files, and each queries the other's index too.
#
# cmake -DBUILD_DIR=... -DSOURCE_DIR=... -DDATA_DIR=... -DCXX=...
#       [-DLAUNCHER=ccache] -DVERSION=x.y.z -DLIBDIR=lib -P InstallConsumerTest.cmake
foreach(v BUILD_DIR SOURCE_DIR DATA_DIR CXX VERSION LIBDIR)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "${v} is not set")
  endif()
endforeach()
if(DEFINED ENV{KINEMATCH_DATA} AND NOT "$ENV{KINEMATCH_DATA}" STREQUAL "")
  set(DATA_DIR "$ENV{KINEMATCH_DATA}")
endif()
set(files
  "${DATA_DIR}/bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_bow_normal_001.bvh"
  "${DATA_DIR}/bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_bye_normal_001.bvh"
  "${DATA_DIR}/hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc")
set(query
  "${DATA_DIR}/bandai-namco/dataset/Bandai-Namco-Research-Motiondataset-1/data/dataset-1_byebye_normal_001.bvh")
foreach(f ${files} ${query})
  if(NOT EXISTS "${f}")
    message("SKIPPED: real data not found (${f}); set KINEMATCH_DATA")
    return()
  endif()
endforeach()

set(work "${BUILD_DIR}/install-test")
set(prefix "${work}/prefix")
file(REMOVE_RECURSE "${work}")
file(MAKE_DIRECTORY "${work}")

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out
                  ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(out "${out}" PARENT_SCOPE)
endfunction()

# 1. Install, and check what landed.
run(${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
set(libdir "${prefix}/${LIBDIR}")
foreach(f
    "bin/kinematch"
    "include/kinematch/core/database.h"
    "include/kinematch/adapters/index_file.h"
    "include/kinematch/adapters/wire/wire_codec.h"
    "include/kinematch/adapters/wire/kinematch_generated.h"
    "include/kinematch/stream/service.h"
    "share/doc/kinematch/LICENSE"
    "share/doc/kinematch/NOTICE"
    "share/bash-completion/completions/kinematch")
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "not installed: ${prefix}/${f}")
  endif()
endforeach()
foreach(f cmake/kinematch/kinematchConfig.cmake
          cmake/kinematch/kinematchConfigVersion.cmake
          cmake/kinematch/kinematchTargets.cmake pkgconfig/kinematch.pc
          libkinematch_core.a libkinematch_adapters.a libkinematch_wire.a
          libkinematch_stream.a)
  if(NOT EXISTS "${libdir}/${f}")
    message(FATAL_ERROR "not installed: ${libdir}/${f}")
  endif()
endforeach()
set(km "${prefix}/bin/kinematch")
run("${km}" --version)
if(NOT out STREQUAL "kinematch ${VERSION}\n")
  message(FATAL_ERROR "kinematch --version printed '${out}'")
endif()

find_program(HELP2MAN help2man)
if(HELP2MAN AND NOT EXISTS "${prefix}/share/man/man1/kinematch.1")
  message(FATAL_ERROR "help2man is installed but the man page is not")
endif()
# The bash completion completes commands and a command's flags.
find_program(BASH bash)
if(BASH)
  set(complete "source '${prefix}/share/bash-completion/completions/kinematch'; \
COMP_WORDS=(kinematch qu); COMP_CWORD=1; _kinematch; echo \"\${COMPREPLY[*]}\"; \
COMP_WORDS=(kinematch query --qu); COMP_CWORD=2; _kinematch; echo \"\${COMPREPLY[*]}\"")
  execute_process(COMMAND ${CMAKE_COMMAND} -E env "PATH=${prefix}/bin:$ENV{PATH}"
                  "${BASH}" -c "${complete}"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0 OR NOT out STREQUAL "query\n--quiet\n")
    message(FATAL_ERROR "bash completion gave '${out}' (${rc}): ${err}")
  endif()
endif()

# 2. Configure and build the consumer against the prefix.
set(launcher)
if(LAUNCHER)
  set(launcher "-DCMAKE_CXX_COMPILER_LAUNCHER=${LAUNCHER}")
endif()
run(${CMAKE_COMMAND} -S "${SOURCE_DIR}/examples/consumer" -B "${work}/consumer"
    -DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_COMPILER=${CXX}" ${launcher}
    "-DCMAKE_PREFIX_PATH=${prefix}")
run(${CMAKE_COMMAND} --build "${work}/consumer")
set(consumer "${work}/consumer/kinematch_consumer")

# 3. The same index both ways, queried both ways.
run("${consumer}" build "${work}/consumer.kmi" ${files})
run("${km}" build --quiet --out "${work}/kinematch.kmi" ${files})
run("${km}" info "${work}/kinematch.kmi")
if(NOT out MATCHES "written by +kinematch ${VERSION}")
  message(FATAL_ERROR "info INDEX does not name the writer:\n${out}")
endif()
set(results)
foreach(index consumer kinematch)
  run("${consumer}" query "${work}/${index}.kmi" "${query}")
  list(APPEND results "${out}")
  run("${km}" query --json --index "${work}/${index}.kmi" "${query}")
  string(REGEX REPLACE ",\"label\":\"[^\"]*\",\"confidence\":[^}]*}" "}" out "${out}")
  list(APPEND results "${out}")
endforeach()
list(GET results 0 expected)
if(NOT expected MATCHES "\"rank\":1,\"motion\":\"[^\"]+\",\"start\":[0-9]+")
  message(FATAL_ERROR "the consumer found no match:\n${expected}")
endif()
foreach(r ${results})
  if(NOT r STREQUAL expected)
    message(FATAL_ERROR "rankings differ:\n${expected}\n--- vs ---\n${r}")
  endif()
endforeach()

# 4. pkg-config's flags build the same program.
find_program(PKG_CONFIG pkg-config)
if(PKG_CONFIG)
  set(ENV{PKG_CONFIG_PATH} "${libdir}/pkgconfig")
  run("${PKG_CONFIG}" --cflags --libs kinematch)
  string(STRIP "${out}" flags)
  separate_arguments(flags UNIX_COMMAND "${flags}")
  run(${LAUNCHER} "${CXX}" -O1 "${SOURCE_DIR}/examples/consumer/main.cc"
      -o "${work}/consumer_pc" ${flags})
  run("${work}/consumer_pc" query "${work}/kinematch.kmi" "${query}")
  if(NOT out STREQUAL expected)
    message(FATAL_ERROR "pkg-config build ranks differently:\n${out}")
  endif()
endif()
message("install, find_package, pkg-config and the consumer: OK")
