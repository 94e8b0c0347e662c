cmake_minimum_required(VERSION 3.25)
project(lsm VERSION 0.1.0 LANGUAGES C CXX)  # C: FindHDF5's C component needs it

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

option(LSM_WERROR "Treat warnings as errors" OFF)
option(LSM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(LSM_BUILD_TESTS "Build the tests" ON)
option(LSM_BUILD_BENCH "Build the benchmarks" ON)
# Vector instructions of the build machine. Results stay bit-identical with or without it:
# IEEE add/mul/div/sqrt are correctly rounded in every width, and contraction is off.
option(LSM_NATIVE "Optimise for the build machine's CPU" ON)
# The Python module (python/, docs/PYTHON.md); not in sanitizer or fuzzing builds (an
# instrumented extension does not load into an uninstrumented python3).
if(LSM_SANITIZE OR LSM_FUZZ)
  set(lsm_python_default OFF)
else()
  set(lsm_python_default ON)
endif()
option(LSM_BUILD_PYTHON "Build the Python module lsm (needs pybind11-dev)" ${lsm_python_default})

# Determinism: no FMA contraction, no fast-math anywhere (same bits for the same inputs).
add_compile_options(-ffp-contract=off -fno-fast-math)
# sqrt without errno: one correctly rounded instruction instead of a libm call the vectoriser
# must keep (the same bits; nothing here reads errno after a math function).
add_compile_options(-fno-math-errno)
# Floating-point operations assumed not to trap (clang's default): a select between two
# computed values may then compute both, so that branch-free passes with a division or
# subtraction on one side vectorise. IEEE results are unchanged (no reassociation, no change
# of rounding; nothing here reads the floating-point exception flags).
add_compile_options(-fno-trapping-math)
if(LSM_NATIVE)
  add_compile_options(-march=native)
endif()
if(LSM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(LSM_FUZZ)  # coverage instrumentation for every library the fuzz targets reach
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer
                      -Wno-pass-failed)  # instrumented loops do not vectorise: not a defect
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SuiteSparse REQUIRED COMPONENTS KLU LDL)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(yaml-cpp 0.7 REQUIRED)
if(NOT TARGET yaml-cpp::yaml-cpp)
  add_library(yaml-cpp::yaml-cpp ALIAS yaml-cpp)
endif()
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

# Debian's python3 with numpy/h5py/matplotlib (the first python3 on PATH may lack them).
function(lsm_python_validator result candidate)
  execute_process(COMMAND "${candidate}" -c "import numpy, h5py, matplotlib, jsonschema"
                  RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
  if(NOT rc EQUAL 0)
    set(${result} FALSE PARENT_SCOPE)
  endif()
endfunction()
find_program(LSM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH VALIDATOR lsm_python_validator)

add_library(lsm_warnings INTERFACE)
target_compile_options(lsm_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion -Wnon-virtual-dtor
  -Wold-style-cast -Wcast-align -Woverloaded-virtual -Wdouble-promotion
  $<$<BOOL:${LSM_WERROR}>:-Werror>)

# ---- core library: physics only, links no YAML/JSON/HDF5 ----
add_library(lsm_params src/lsm/params.cpp)
target_include_directories(lsm_params PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(lsm_params PRIVATE lsm_warnings)

add_library(lsm_core
  src/lsm/lattice.cpp
  src/lsm/forces.cpp
  src/lsm/contacts.cpp
  src/lsm/friction.cpp
  src/lsm/friction_lsm.cpp
  src/lsm/stepper.cpp
  src/lsm/energy_ledger.cpp
  src/lsm/state_check.cpp
  src/lsm/stability.cpp
  src/lsm/digest.cpp)
target_include_directories(lsm_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
# Eigen (the friction solve's small dense factors) as scalar code: its vector kernels would use
# FMA and sum in another order with -march=native, and results must not depend on the CPU.
target_compile_definitions(lsm_core PUBLIC EIGEN_DONT_VECTORIZE)
target_link_libraries(lsm_core
  PUBLIC lsm_params Eigen3::Eigen OpenMP::OpenMP_CXX
  PRIVATE lsm_warnings SuiteSparse::KLU SuiteSparse::LDL SuiteSparse::AMD OpenSSL::Crypto)

# ---- the schema, compiled in: it is the contract the loader validates against ----
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/schemas/scenario.schema.json LSM_SCENARIO_SCHEMA)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS schemas/scenario.schema.json)
configure_file(cmake/scenario_schema.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/scenario_schema.hpp @ONLY)

# ---- scenario loading: YAML validated against the compiled-in schema -> lsm::Params ----
add_library(lsm_scenario
  runner/schema.cpp
  runner/scenario.cpp)
target_include_directories(lsm_scenario PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/runner
                                               ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(lsm_scenario
  PUBLIC lsm_params yaml-cpp::yaml-cpp nlohmann_json::nlohmann_json
  PRIVATE lsm_warnings OpenSSL::Crypto)

# ---- run driver and outputs (used by the runner and the tests) ----
add_library(lsm_io
  runner/files.cpp
  runner/h5.cpp
  runner/checkpoint.cpp
  runner/snapshots.cpp
  runner/series.cpp
  runner/events.cpp
  runner/grains.cpp
  runner/summary.cpp
  runner/output_dir.cpp
  runner/memory.cpp
  runner/resume.cpp
  runner/outputs.cpp
  runner/sweep.cpp
  runner/run.cpp
  runner/step_limit.cpp
  runner/thread_tuner.cpp)
target_include_directories(lsm_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/runner)
target_compile_definitions(lsm_io PUBLIC LSM_VERSION="${PROJECT_VERSION}")
target_link_libraries(lsm_io
  PUBLIC lsm_core lsm_scenario nlohmann_json::nlohmann_json
  PRIVATE lsm_warnings hdf5::hdf5_cpp hdf5::hdf5 OpenSSL::Crypto)

# The Python module links these libraries into a shared object: position-independent code.
# Without semantic interposition the compiler treats their functions as it does in the
# executables (Debian builds those position-independent too, -fPIE): the same code, the same bits.
if(LSM_BUILD_PYTHON)
  foreach(lib lsm_params lsm_core lsm_scenario lsm_io)
    set_target_properties(${lib} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    target_compile_options(${lib} PRIVATE -fno-semantic-interposition)
  endforeach()
endif()

add_executable(lsm-runner runner/main.cpp)
target_link_libraries(lsm-runner PRIVATE lsm_io CLI11::CLI11 lsm_warnings)

# cmake --install build [--prefix DIR]: the runner, the schemas, the scenarios, the analysis
# scripts and the docs (share/lsm/...).
include(GNUInstallDirs)
install(TARGETS lsm-runner RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY schemas scenarios DESTINATION ${CMAKE_INSTALL_DATADIR}/lsm)
install(DIRECTORY analysis/ DESTINATION ${CMAKE_INSTALL_DATADIR}/lsm/analysis
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES README.md CHANGELOG.md CITATION.cff DESTINATION ${CMAKE_INSTALL_DOCDIR})

# cpack -G DEB (in the build directory): a Debian package "lsm" of what cmake --install
# installs, under /usr. For other machines, package the portable preset's build (no
# -march=native). Depends: the Debian 12 packages of the libraries lsm-runner links (readelf -d
# NEEDED); the analysis scripts and the Python module want Python with numpy, h5py, matplotlib.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME lsm)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Lattice Solid Model with intrinsic friction (Place & Mora 1999): simulator and runner")
set(CPACK_PACKAGE_CONTACT "lsm maintainers <lsm@localhost>")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "libc6, libgcc-s1, libstdc++6, libgomp1, libklu1, libldl2, libamd2, libyaml-cpp0.7, libhdf5-103-1, libhdf5-cpp-103-1, libssl3")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "python3, python3-numpy, python3-h5py, python3-matplotlib")
include(CPack)

if(LSM_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(LSM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(LSM_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# libFuzzer targets (clang only): cmake -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14
#   -DLSM_FUZZ=ON; tools/fuzz.sh builds and runs them.
option(LSM_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
if(LSM_FUZZ)
  add_executable(fuzz_scenario fuzz/fuzz_scenario.cpp)
  target_link_libraries(fuzz_scenario PRIVATE lsm_scenario)
  target_link_options(fuzz_scenario PRIVATE -fsanitize=fuzzer)
  add_executable(fuzz_checkpoint fuzz/fuzz_checkpoint.cpp)
  target_link_libraries(fuzz_checkpoint PRIVATE lsm_io)
  target_link_options(fuzz_checkpoint PRIVATE -fsanitize=fuzzer)
  add_executable(fuzz_state fuzz/fuzz_state.cpp)
  target_link_libraries(fuzz_state PRIVATE lsm_core)
  target_link_options(fuzz_state PRIVATE -fsanitize=fuzzer)
endif()
