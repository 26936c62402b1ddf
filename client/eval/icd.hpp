#pragma once
// The intersection configuration descriptor (ICD) of Sun, Chen and Funkhouser, "Fuzzy geodesics
// and consistent sparse correspondences for deformable shapes", SGP 2010 — the permutation
// test's symmetry-blind baseline (docs/design.md §5). Reconstructed from the paper's public description;
// the paper is not in shared/, so every choice below that the description leaves open is marked
// GUESS and was made by us, not taken from the authors' code.
//
// Fuzzy geodesic between points a and b (the paper: a geodesic seen as the indicator function
// of its points, smoothed so that it is stable under small metric perturbations):
//   F_ab(x) = exp(−(d(a, x) + d(x, b) − d(a, b))² / σ²),
// which is 1 exactly on shortest paths from a to b and decays with the excess length of the
// detour through x.
//   GUESS 1: the Gaussian of the excess length (not of its ratio to d(a, b)); σ in area-1 units,
//            default 0.02 (≈ 2-3 mean edge lengths on the 11k-22k-vertex SHREC'07 meshes).
//   GUESS 2: d is the heat-method geodesic distance of core/geodesic.hpp (t = h²).
// Intersection of two fuzzy geodesics: the area of their product,
//   I(ab, cd) = Σ_v M_vv F_ab(v) F_cd(v)   (lumped mass, area-1 mesh),
// large when the two geodesics cross, small when they pass apart.
//   GUESS 3: the product t-norm and the lumped-mass integral; no normalisation by the fuzzy
//            geodesics' own areas.
// Intersection configuration of an ordered point set p_1 … p_n: I for every unordered pair of
// point pairs {ab, cd} with four distinct points (3·C(n, 4) values: 15 for n = 5).
//   GUESS 4: pairs of pairs sharing an endpoint are left out (they always meet at that point).
// Comparing configurations under a permutation π of the second set's points:
//   ICD(π) = Σ_{ab, cd} |I_A(ab, cd) − I_B(π(a)π(b), π(c)π(d))| / max(I_A, I_B, ε) over the same
//   pairs of pairs.
//   GUESS 5: the relative difference (so a crossing that exists on both shapes counts whatever
//            its intersection area), ε = 1e-3·σ² to keep disjoint pairs from dividing by 0.
// Everything here is intrinsic and unsigned, so ICD cannot tell a map from its mirror image:
// that is what the SRD adds (paper §6).

#include <vector>

#include <Eigen/Core>

#include "core/laplacian.hpp"

namespace srd::eval {

struct IcdOptions {
  double sigma = 0.02;  // GUESS 1, area-1 units
};

// Per point set on one mesh: the intersection table. Holds n and I for every pair of point
// pairs (a < b, c < d, {a, b} ∩ {c, d} = ∅), addressed by intersection(a, b, c, d).
class IntersectionConfiguration {
 public:
  IntersectionConfiguration() = default;
  // `distances` is V × n: geodesic distance from each of the n points to every vertex
  // (area-1 units); `mass` the lumped mass matrix diagonal of the same mesh. Throws
  // kInvalidArgument on mismatched sizes or n < 4.
  IntersectionConfiguration(const Eigen::MatrixXd& distances, const Eigen::VectorXd& mass,
                            const IcdOptions& options = {});

  // I(ab, cd) for four distinct point positions, in any order within and between the pairs.
  double intersection(int a, int b, int c, int d) const;
  int num_points() const { return n_; }
  double sigma() const { return sigma_; }

 private:
  int pair_index(int a, int b) const;
  int n_ = 0;
  double sigma_ = 0;
  Eigen::MatrixXd table_;  // pair × pair, symmetric; pairs a < b in lexicographic order
};

// ICD(π) of GUESS 5: `perm[i]` is the point of B assigned to point i of A.
double icd_cost(const IntersectionConfiguration& a, const IntersectionConfiguration& b,
                const std::vector<int>& perm);

}  // namespace srd::eval
