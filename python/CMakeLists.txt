# The `kinematch` Python module (pybind11; python/kinematch_module.cc), built
# into build/python/ and installed into the interpreter's site directory
# below the install prefix (KINEMATCH_PYTHON_INSTALL_DIR). Two helpers for
# its tests and benchmark: kinematch_wire_sample (the C++ side of the wire
# round trips) and kinematch_query_bench (the in-process C++ search that
# tools/scripts/bench_python.py compares Index.query with).
#
# The module links the static libraries into a shared object, so they are
# compiled as position-independent code while the module is built; with
# -fno-semantic-interposition, so that GCC still inlines and optimises calls
# between their own functions as it does for the executables (-fPIE): PIC
# costs the CLI nothing measurable then.
set(KINEMATCH_PIC_TARGETS kinematch_core kinematch_adapters kinematch_wire
                          kinematch_stream kinematch_tools)
set_target_properties(${KINEMATCH_PIC_TARGETS}
  PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  foreach(t ${KINEMATCH_PIC_TARGETS})
    target_compile_options(${t} PRIVATE -fno-semantic-interposition)
  endforeach()
endif()

pybind11_add_module(kinematch_python MODULE kinematch_module.cc)
set_target_properties(kinematch_python PROPERTIES
  OUTPUT_NAME kinematch
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_link_libraries(kinematch_python PRIVATE
  kinematch_tools kinematch::wire kinematch_warnings)

# The interpreter the module is for: tools/test.sh runs pytest with it.
file(WRITE ${CMAKE_BINARY_DIR}/python/interpreter "${Python_EXECUTABLE}")

add_executable(kinematch_wire_sample wire_sample.cc)
target_link_libraries(kinematch_wire_sample PRIVATE
  kinematch_tools kinematch::wire kinematch_warnings)
add_executable(kinematch_query_bench query_bench.cc)
target_link_libraries(kinematch_query_bench PRIVATE
  kinematch_tools kinematch_warnings)

# Where `cmake --install build --prefix P` puts the module: the
# interpreter's platlib relative to the prefix it lives under. Debian's
# python3 searches /usr/local/lib/python3.X/dist-packages, so that gives
# P/lib/python3.X/dist-packages; an interpreter with the plain posix_prefix
# scheme gives P/lib/python3.X/site-packages.
if(NOT DEFINED KINEMATCH_PYTHON_INSTALL_DIR)
  execute_process(
    COMMAND ${Python_EXECUTABLE} -c [=[
import os, sys, sysconfig
lib = sysconfig.get_path("platlib")
for base in ("/usr/local", sys.prefix, sys.base_prefix):
    if lib.startswith(base + "/"):
        print(os.path.relpath(lib, base), end="")
        break
else:
    print("lib/python%d.%d/site-packages" % sys.version_info[:2], end="")
]=]
    OUTPUT_VARIABLE KINEMATCH_PY_REL RESULT_VARIABLE KINEMATCH_PY_RC)
  if(NOT KINEMATCH_PY_RC EQUAL 0 OR KINEMATCH_PY_REL STREQUAL "")
    set(KINEMATCH_PY_REL
        lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/site-packages)
  endif()
  set(KINEMATCH_PYTHON_INSTALL_DIR ${KINEMATCH_PY_REL} CACHE STRING
      "Python module install directory, relative to CMAKE_INSTALL_PREFIX")
endif()
install(TARGETS kinematch_python
  LIBRARY DESTINATION ${KINEMATCH_PYTHON_INSTALL_DIR})
