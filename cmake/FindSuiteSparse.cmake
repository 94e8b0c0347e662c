# Find SuiteSparse components on systems whose SuiteSparse ships neither CMake configs nor
# pkg-config files (Debian 12: SuiteSparse 5.12). Creates imported targets named like the
# config packages of SuiteSparse >= 7 (SuiteSparse::KLU, ...), so code does not change when a
# newer distribution provides its own configs.
#
#   find_package(SuiteSparse REQUIRED COMPONENTS KLU [UMFPACK] [CHOLMOD] [LDL] [AMD])

set(_lsm_ss_deps_KLU AMD COLAMD BTF)
set(_lsm_ss_deps_UMFPACK AMD)
set(_lsm_ss_deps_CHOLMOD AMD COLAMD CAMD CCOLAMD)
set(_lsm_ss_deps_LDL "")

find_path(SuiteSparse_INCLUDE_DIR SuiteSparse_config.h PATH_SUFFIXES suitesparse)
find_library(SuiteSparse_CONFIG_LIBRARY suitesparseconfig)

function(_lsm_ss_import name header lib)
  string(TOLOWER "${lib}" _l)
  find_library(SuiteSparse_${name}_LIBRARY ${_l})
  find_path(SuiteSparse_${name}_INCLUDE_DIR ${header} PATH_SUFFIXES suitesparse)
  if(SuiteSparse_${name}_LIBRARY AND SuiteSparse_${name}_INCLUDE_DIR)
    set(SuiteSparse_${name}_FOUND TRUE PARENT_SCOPE)
    if(NOT TARGET SuiteSparse::${name})
      add_library(SuiteSparse::${name} UNKNOWN IMPORTED)
      set_target_properties(SuiteSparse::${name} PROPERTIES
        IMPORTED_LOCATION "${SuiteSparse_${name}_LIBRARY}"
        INTERFACE_INCLUDE_DIRECTORIES "${SuiteSparse_${name}_INCLUDE_DIR}"
        INTERFACE_LINK_LIBRARIES "${SuiteSparse_CONFIG_LIBRARY}")
    endif()
  else()
    set(SuiteSparse_${name}_FOUND FALSE PARENT_SCOPE)
  endif()
endfunction()

set(_lsm_ss_all "")
foreach(c IN LISTS SuiteSparse_FIND_COMPONENTS)
  list(APPEND _lsm_ss_all ${_lsm_ss_deps_${c}} ${c})
endforeach()
list(REMOVE_DUPLICATES _lsm_ss_all)
foreach(c IN LISTS _lsm_ss_all)
  string(TOLOWER "${c}" _h)
  _lsm_ss_import(${c} "${_h}.h" ${c})
endforeach()
foreach(c IN LISTS SuiteSparse_FIND_COMPONENTS)
  foreach(d IN LISTS _lsm_ss_deps_${c})
    if(TARGET SuiteSparse::${c} AND TARGET SuiteSparse::${d})
      set_property(TARGET SuiteSparse::${c} APPEND PROPERTY INTERFACE_LINK_LIBRARIES SuiteSparse::${d})
    endif()
  endforeach()
endforeach()

if(SuiteSparse_INCLUDE_DIR AND EXISTS "${SuiteSparse_INCLUDE_DIR}/SuiteSparse_config.h")
  file(STRINGS "${SuiteSparse_INCLUDE_DIR}/SuiteSparse_config.h" _v REGEX "define SUITESPARSE_MAIN_VERSION|define SUITESPARSE_SUB_VERSION")
  string(REGEX REPLACE ".*MAIN_VERSION[ \t]+([0-9]+).*SUB_VERSION[ \t]+([0-9]+).*" "\\1.\\2" SuiteSparse_VERSION "${_v}")
endif()

include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(SuiteSparse
  REQUIRED_VARS SuiteSparse_INCLUDE_DIR SuiteSparse_CONFIG_LIBRARY
  VERSION_VAR SuiteSparse_VERSION
  HANDLE_COMPONENTS)
