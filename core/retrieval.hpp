#pragma once
// The scores of Retrieve (docs/design.md §3 retrieval), over core types only: a prefilter by a global
// descriptor, then a rerank of the best candidates by the matcher's answer. srd-server's
// ShapeService (server/shape_service_retrieve.cpp) picks the candidates and encodes the answer;
// what decides the ranking is here, shared with the evaluation.

#include <limits>
#include <vector>

#include <Eigen/Core>

#include "core/features.hpp"
#include "core/matcher.hpp"

namespace srd {

// What the prefilter compares, computed once per stored shape.
struct GlobalDescriptor {
  int bins = 0;              // k of the server's SRDs
  Eigen::VectorXd hks;       // the extreme points' HKS in descending order, zero-padded to max_extreme_points
  Eigen::VectorXd srd_mean;  // the mean of the tuple SRD histograms (k², row-major); zero when fewer than 4 extremes
};

// `features` described with the server's `parameters` (their bins and max_extreme_points).
GlobalDescriptor global_descriptor(const ShapeFeatures& features, const FeatureParameters& parameters);

// L1 distance of the HKS parts plus L1 distance of the SRD parts, the candidate's SRD part
// reflected, bin (i, j) ↔ (k−1−i, k−1−j), for kMirror, the smaller of both for kAny.
double prefilter_distance(const GlobalDescriptor& query, const GlobalDescriptor& candidate, Chirality chirality);

// A candidate's rerank score: srd_cost + rerank_distortion_weight · distortion, where srd_cost
// is the match's SRD cost per cyclic tuple (+inf when SRD cannot decide: fewer than 4 extreme
// points) and distortion the geodesic distortion of its extreme assignment. The SRD alone decides
// orientation but hardly sees limb lengths, so with it alone an orientation-preserving but
// non-isometric map (a chiral body's mirror with its left and right limbs swapped) can score
// like a pose; the distortion term sees it (ServerOptions::rerank_distortion_weight).
struct RerankScore {
  double score = std::numeric_limits<double>::infinity();
  double srd_cost = std::numeric_limits<double>::infinity();
  double distortion = 0;
  bool mirrored = false;  // kAny: the mirrored comparison was the smaller
  double chirality_margin = std::numeric_limits<double>::quiet_NaN();  // MatchResult::chirality_margin
};

// The query matched against every candidate (the matcher's defaults with `chirality`), in
// parallel, each into its own slot: deterministic.
std::vector<RerankScore> rerank(const ShapeFeatures& query, const std::vector<const ShapeFeatures*>& candidates,
                                Chirality chirality, double rerank_distortion_weight);

}  // namespace srd
