# The Python module `lsm` (docs/PYTHON.md): a package in build/python/lsm, the pure-Python part
# (lsm/__init__.py) beside the compiled one (lsm/_lsm*.so), which links the same libraries as
# lsm-runner (the loader, the lattice builder, the stepper, the checkpoint reader, the run).
#   PYTHONPATH=build/python /usr/bin/python3 -c "import lsm"
# Debian's python3 and pybind11 (pybind11-dev); the headers of both are SYSTEM includes, so
# the project's warnings (and -Werror) apply to lsm_module.cpp alone.
set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The python3 the module is built for")
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)

# NO_EXTRAS: no link-time optimisation or stripping (the core's code is the runner's).
pybind11_add_module(lsm_python MODULE NO_EXTRAS lsm_module.cpp)
set_target_properties(lsm_python PROPERTIES
  OUTPUT_NAME _lsm
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/lsm)
target_link_libraries(lsm_python PRIVATE lsm_io lsm_warnings)

# The pure-Python part, copied at build time (edits reach build/python with the next build).
set(lsm_py_sources __init__.py errors.py)
foreach(f ${lsm_py_sources})
  add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/python/lsm/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/lsm/${f}
            ${CMAKE_BINARY_DIR}/python/lsm/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lsm/${f})
  list(APPEND lsm_py_outputs ${CMAKE_BINARY_DIR}/python/lsm/${f})
endforeach()
add_custom_target(lsm_python_sources ALL DEPENDS ${lsm_py_outputs})
add_dependencies(lsm_python lsm_python_sources)

# cmake --install: PREFIX/lib/python3.X/dist-packages/lsm, where Debian's python3 looks for
# packages under /usr/local and /usr; for the user prefix ~/.local (the README's example) it
# looks in lib/python3.X/site-packages instead. The prefix is known only when installing, so
# the choice is made then; a value given here is used as it is.
set(LSM_PYTHON_INSTALL_DIR "" CACHE STRING
    "Where cmake --install puts the Python package lsm, relative to the prefix (empty: lib/python3.X/site-packages for ~/.local, else lib/python3.X/dist-packages)")
set(lsm_py_version "${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}")
# (for tests/: the directory an install into a prefix other than ~/.local takes)
set(LSM_PYTHON_PREFIX_DIR "lib/python${lsm_py_version}/dist-packages" PARENT_SCOPE)
install(CODE "
  set(lsm_pydir \"${LSM_PYTHON_INSTALL_DIR}\")
  if(lsm_pydir STREQUAL \"\")
    get_filename_component(lsm_prefix \"\${CMAKE_INSTALL_PREFIX}\" REALPATH)
    get_filename_component(lsm_user \"\$ENV{HOME}/.local\" REALPATH)
    if(lsm_prefix STREQUAL lsm_user)
      set(lsm_pydir lib/python${lsm_py_version}/site-packages)
    else()
      set(lsm_pydir lib/python${lsm_py_version}/dist-packages)
    endif()
  endif()
  file(INSTALL \"$<TARGET_FILE:lsm_python>\" ${lsm_py_outputs}
       DESTINATION \"\${CMAKE_INSTALL_PREFIX}/\${lsm_pydir}/lsm\")
")
