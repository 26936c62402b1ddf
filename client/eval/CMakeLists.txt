# srd_eval: the paper's §6 evaluation (docs/design.md §5) as a library of its own, linked by the srd CLI
# and the tests — the permutation test and the hand handedness split (evaluation.hpp), ICD
# (icd.hpp, the permutation test's baseline), the SHREC'07 / BIM readers (shrec.hpp), the
# evaluation geodesics (exact_geodesic.hpp) and the KLF11 summaries (klf11.hpp). srd_core keeps
# only the method's numerics. CGAL (header-only, GPL-3+) is a private dependency: only
# exact_geodesic.cpp and remesh.cpp (the remeshed humans of issue 22) include it, no header does.
find_package(CGAL REQUIRED)
add_library(srd_eval STATIC evaluation.cpp icd.cpp shrec.cpp exact_geodesic.cpp klf11.cpp remesh.cpp chirality.cpp
            retrieval.cpp)
target_link_libraries(srd_eval PUBLIC srd_core PRIVATE CGAL::CGAL)
