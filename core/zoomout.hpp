#pragma once
// ZoomOut (Melzi, Ren, Rodolà, Sharma, Wonka, Ovsjanikov, SIGGRAPH Asia 2019): refines a dense
// pointwise map by spectral upsampling. With M-orthonormal Laplace-Beltrami bases Φ_s, Φ_t and
// the map T (source vertex → target vertex), repeat for k = k_start, k_start + step, … k_end:
//   C_k = Φ_s[:, :k]ᵀ M_s Φ_t[T, :k]                      (the k × k functional map T induces)
//   T(i) = argmin_j ‖Φ_t[j, :k] C_kᵀ − Φ_s[i, :k]‖        (the pointwise map C_k induces)
// Each step keeps the map consistent with a functional map of one more frequency band, which
// smooths out the local noise of the initial map; it does not undo a global left/right flip
// (a flipped map is itself consistent).
#include <vector>
#include <Eigen/Core>

namespace srd {

struct ZoomOutOptions {
  int k_start = 4;   // the first basis size (the constant and the lowest frequencies)
  int k_end = 40;    // the last basis size; at most the columns of both bases
  int step = 2;
  // Source vertices that estimate C_k and follow the map between steps (an even stride through
  // the vertex ids, their mass rescaled to the total); every vertex is mapped after the last
  // step. 0: all vertices (the original algorithm; measured 5-30 s per SHREC'07 pair at k = 40).
  int samples = 2000;
};

// `map` has one target vertex per source vertex. Throws kInvalidArgument on sizes that do not
// fit (bases with fewer than k_end columns, a mass of the wrong length, a vertex out of range).
// The same as functional_to_pointwise of zoomout_functional_map, for every source vertex.
std::vector<int> zoomout_refine(const Eigen::MatrixXd& source_basis, const Eigen::VectorXd& source_mass,
                                const Eigen::MatrixXd& target_basis, const std::vector<int>& map,
                                const ZoomOutOptions& options = {});

// The k_end × k_end functional map C the iteration ends with (estimated on the working set from
// the map of the step before), without the last pointwise step over every vertex, so that
// several runs can be compared on a few vertices before one is converted whole.
Eigen::MatrixXd zoomout_functional_map(const Eigen::MatrixXd& source_basis, const Eigen::VectorXd& source_mass,
                                       const Eigen::MatrixXd& target_basis, const std::vector<int>& map,
                                       const ZoomOutOptions& options = {});

// The pointwise map C induces on the given source vertices (all when `vertices` is empty): for
// each, the target vertex j minimising ‖Φ_t[j, :k] Cᵀ − Φ_s[i, :k]‖ with k = C's size.
std::vector<int> functional_to_pointwise(const Eigen::MatrixXd& c, const Eigen::MatrixXd& source_basis,
                                         const Eigen::MatrixXd& target_basis, const std::vector<int>& vertices = {});

}  // namespace srd
