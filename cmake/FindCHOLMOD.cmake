# FindCHOLMOD — SuiteSparse's CHOLMOD (Debian libsuitesparse-dev ships no CMake config for it).
#
# Defines the imported target CHOLMOD::CHOLMOD and CHOLMOD_INCLUDE_DIR / CHOLMOD_LIBRARIES.
# CHOLMOD needs amd, camd, colamd, ccolamd and suitesparseconfig beside it; BLAS/LAPACK are
# pulled in by libcholmod.so itself (which libblas.so.3 is used is chosen by update-alternatives).

find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(CHOLMOD_LIBRARY cholmod)
foreach(dep amd camd colamd ccolamd suitesparseconfig)
  string(TOUPPER ${dep} DEP)
  find_library(CHOLMOD_${DEP}_LIBRARY ${dep})
  list(APPEND _cholmod_deps CHOLMOD_${DEP}_LIBRARY)
endforeach()

include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(CHOLMOD
  REQUIRED_VARS CHOLMOD_LIBRARY CHOLMOD_INCLUDE_DIR ${_cholmod_deps})

if(CHOLMOD_FOUND AND NOT TARGET CHOLMOD::CHOLMOD)
  set(CHOLMOD_LIBRARIES ${CHOLMOD_LIBRARY})
  foreach(dep ${_cholmod_deps})
    list(APPEND CHOLMOD_LIBRARIES ${${dep}})
  endforeach()
  add_library(CHOLMOD::CHOLMOD INTERFACE IMPORTED)
  set_target_properties(CHOLMOD::CHOLMOD PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${CHOLMOD_INCLUDE_DIR}"
    INTERFACE_LINK_LIBRARIES "${CHOLMOD_LIBRARIES}")
endif()
mark_as_advanced(CHOLMOD_INCLUDE_DIR CHOLMOD_LIBRARY ${_cholmod_deps})
