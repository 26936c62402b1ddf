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

// ---- The retrieval vector (docs/design.md §3 retrieval; docs/retrieval.md) ----
//
// One fixed-size float vector per shape, from its stored features alone, compared by L1 distance:
// five spectral and geodesic signatures, each scaled so that its typical distance between two
// SHREC'07 shapes (the median over meshes 1-10 of each class) is 1, times its weight —
//   ShapeDNA: log λ₁ … log λ₁₉ of the area-1 spectrum (Reuter et al. 2006);
//   the extreme points' HKS, descending, zero-padded to max_extreme_points;
//   the sparse points' geodesic distance distribution: 16 bins over [0, 3) of d / mean d;
//   the kernel spectrum: log(μᵢ / n), i = 1 … 10, the largest eigenvalues of the sparse points'
//     n × n Gaussian affinity exp(−(d / median d)²) of their geodesics (the spectrum of the
//     Jain-Zhang embedding's kernel, Jain & Zhang 2007, at a fixed width): how the sparse points
//     cluster into parts, whatever their order;
//   the HKS quantiles: log HKS of all sparse points at the 16 levels (j + ½) / 16, linearly
//     interpolated between the sorted values (not only the extremes').
// All five are isometry invariant and blind to a reflection: chirality is the rerank's (below).
// The weights and the two new parts' parameters were chosen on SHREC'07 meshes 1-10 of each class
// (docs/retrieval.md, "The skeleton and kernel signatures"; docs/design.md §6.11).
struct RetrievalVectorWeights {
  double shape_dna = 2, hks = 1, geodesic_histogram = 1, kernel_spectrum = 3, hks_quantiles = 1;
  bool operator==(const RetrievalVectorWeights&) const = default;
};
inline constexpr int kGeodesicHistogramBins = 16;
inline constexpr int kKernelSpectrumSize = 10;
inline constexpr int kHksQuantiles = 16;
// The vector's size for shapes computed with `parameters` (the same for every stored shape).
int retrieval_vector_size(const FeatureParameters& parameters);
// Throws kInvalidArgument when `features` were computed with other parameters' sizes.
std::vector<float> retrieval_vector(const ShapeFeatures& features, const RetrievalVectorWeights& weights = {});
// L1; kInvalidArgument for unequal sizes.
double retrieval_distance(const std::vector<float>& a, const std::vector<float>& b);

// Query expansion over the collection: the distance of x to the query becomes the mean of its
// distances to the query and to the query's `neighbours` (its nearest stored shapes by
// retrieval_distance). `query_distances[x]`, `neighbour_distances[n][x]`: distances to each
// candidate x. Returns the expanded distance per candidate.
std::vector<double> expanded_distances(const std::vector<double>& query_distances,
                                       const std::vector<std::vector<double>>& neighbour_distances);

// The expanded distances (expanded_distances, the same values bit for bit) of the candidates
// nearest the query, without expanding all of them: `raw` is ascending (the candidates in raw
// order, raw[x] = retrieval_distance(query, *vectors[x])), `neighbour_raw[n]` the query's own
// distance to neighbours[n]. Candidates are expanded in raw order, in growing blocks, until the
// triangle inequality of L1 bounds every later one's expanded distance, (raw + Σₙ max(0, raw −
// neighbour_raw[n])) / (neighbours + 1) with a margin for the float differences, strictly above
// the `count`-th smallest computed so far. Returns the expanded distances of a raw-order prefix,
// which holds the first `count` candidates by expanded distance under any order of ties (every
// candidate left out is strictly farther). The first block is 2 · count (at least 64): for
// srd-server's exact scan at 10k stored shapes and max_rerank 256, 514 of the 10,000 candidates
// when it suffices (docs/design.md §6.1). kInvalidArgument for unequal sizes or `raw` not ascending.
std::vector<double> expanded_prefix(const std::vector<double>& raw, const std::vector<const std::vector<float>*>& vectors,
                                    const std::vector<const std::vector<float>*>& neighbours,
                                    const std::vector<double>& neighbour_raw, int count);

// ---- Collection-aware re-ranking (docs/design.md §6.10; docs/retrieval.md) ----
//
// A query's nearest candidates re-ranked by the neighbour structure of the collection around
// them. The input is the pool's distance matrix: row and column 0 the query, 1 … R its R nearest
// candidates by retrieval_distance (in that order), symmetric with a zero diagonal; every
// neighbour list is taken within the pool, so the eval (which has every distance) and a server
// (which computes the R × R distances of its candidates' vectors) compute the same numbers.
// Returns the R candidates' re-ranked distances (ascending is better; candidates beyond the pool
// rank after all of them, in their order):
//   kKReciprocal — Zhong et al. 2017: each member's k1-reciprocal set (i ∈ N(j, k1) and j ∈
//     N(i, k1), N including the member itself), expanded by the reciprocal sets of half the size
//     of its members that share more than 2/3 of theirs with it, weighted by exp(−d / d_max of
//     the row), averaged over the k2 nearest (local query expansion); the distance
//     (1 − λ) · Jaccard(query, x) + λ · d(query, x) / d_max(query).
//   kDiffusion — Zhou et al. 2004 manifold ranking on the pool's symmetric kNN graph: W_ij =
//     exp(−d_ij² / (σ_i σ_j)), σ_i the distance to i's k-th nearest (local scaling), kept where
//     j is among i's k nearest or i among j's; S = D^-½ W D^-½; f = (I − αS)⁻¹ e_query solved
//     by Eigen's LU; the distance 1 − f_x / max f over the candidates.
//   kContextual — Jégou et al. 2007's contextual dissimilarity, one step: d(q, x) / √(r_q r_x),
//     r_i the mean distance from i to its k nearest in the pool.
// kInvalidArgument for a matrix that is not square, has fewer than 2 rows, or parameters out of
// range (k ≥ 1, k2 ≥ 1, λ in [0, 1], α in [0, 1)).
enum class CollectionRerank { kNone, kKReciprocal, kDiffusion, kContextual };
struct CollectionRerankOptions {
  CollectionRerank method = CollectionRerank::kNone;
  int pool = 64;        // R: how many of the query's nearest are re-ranked
  int k = 6;            // k1 (k-reciprocal), the graph's k (diffusion), the context's k
  int k2 = 1;           // k-reciprocal's local query expansion (1: none)
  double lambda = 0.3;  // k-reciprocal: the original distance's share
  double alpha = 0.9;   // diffusion
};
std::vector<double> collection_rerank(const Eigen::MatrixXd& pool_distances, const CollectionRerankOptions& options);
// The k-reciprocal re-ranking chosen on SHREC'07 meshes 1-10 and 1-5 of each class (the sum of
// NN + FT + ST + DCG on both collections; docs/retrieval.md), over today's retrieval vector (the
// largest sum on meshes 1-10 alone too): `srd eval retrieval`'s k_reciprocal, Retrieve's default
// (RetrievalOptions::collection; srd-server --retrieval-collection-rerank none turns it off).
// (Over the previous 47-float vector the same rule chose k2 = 3, λ = 0.)
inline constexpr CollectionRerankOptions kChosenCollectionRerank{
    .method = CollectionRerank::kKReciprocal, .pool = 96, .k = 6, .k2 = 4, .lambda = 0.1};

// Every candidate's collection-aware distance to a query: `raw[x]` the query's retrieval
// distance to candidate x, `vectors[x]` x's retrieval vector. The pool is the first
// options.pool candidates by (raw, position), its distances those raw ones and the vectors'
// retrieval_distance; a pool member's distance is its collection_rerank value (equal values
// parted by one ulp each in pool order), any other candidate's the pool's largest + 1 + raw:
// after every pool member, in raw order. kNone, or an
// empty collection: `raw` unchanged. kInvalidArgument for unequal sizes (and collection_rerank's).
std::vector<double> collection_reranked_distances(const std::vector<double>& raw,
                                                  const std::vector<const std::vector<float>*>& vectors,
                                                  const CollectionRerankOptions& options);

// ShapeDNA, the baselines: L2 of log λᵢ, or of λᵢ / i, i = 1 … (the area-1 spectrum's pairs).
enum class ShapeDna { kLog, kOverIndex };
double shape_dna_distance(const ShapeFeatures& a, const ShapeFeatures& b, ShapeDna variant);

// ---- The previous prefilter (kept as the evaluation's "previous score") ----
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

// A candidate's rerank score, from one kAny match of the query against it (rerank()):
// srd_cost + rerank_distortion_weight · distortion, where srd_cost is that match's SRD cost per
// cyclic tuple (MatchResult::cost / tuples: the chosen candidate's C(π) under the comparison its
// decision score of docs/design.md §4.1 preferred; +inf when SRD cannot decide: fewer than 4
// extreme points) and distortion the geodesic distortion of its extreme assignment. So the score
// is the match's similarity up to handedness: where the protrusion frame overrode `mirrored`,
// srd_cost stays the cost of the comparison the decision score preferred. The SRD alone hardly
// sees limb lengths, so with it alone an orientation-preserving but non-isometric map (a chiral
// body's mirror with its left and right limbs swapped) can score like a pose; the distortion term
// sees it (ServerOptions::rerank_distortion_weight). The handedness fields are the match's own
// decision (MatchResult), exactly what a Match RPC or `srd match --chirality any` with the same
// features reports.
struct RerankScore {
  double score = std::numeric_limits<double>::infinity();
  double srd_cost = std::numeric_limits<double>::infinity();
  double distortion = 0;
  bool mirrored = false;  // the kAny decision, MatchResult::chosen_candidate().mirrored (false when SRD cannot decide)
  double chirality_margin = std::numeric_limits<double>::quiet_NaN();  // MatchResult::chirality_margin
  double chirality_frame = std::numeric_limits<double>::quiet_NaN();   // MatchResult::chirality_frame
};

// The fused score of Retrieve: the (expanded) retrieval distance plus rerank_weight times the
// match's rerank score (+inf when SRD cannot decide, so such shapes come last). The match term
// is ≥ 0, so the fused score is never below the distance: Retrieve stops matching once the next
// candidate's distance cannot beat the k-th fused score (ShapeService::retrieve).
double fused_score(double distance, const RerankScore& rerank, double rerank_weight);

// Retrieve's rerank runs in batches of rerank_batch candidates (in expanded-distance order) until
// rerank_decided. One srd-server and srd-router's merge (docs/design.md §6.2) run this same rule.
// How many of the candidates reranked so far (their `mirrored` and fused scores) are still
// missing from the first k answers: k minus those of the wanted handedness (any, for kAny) with a
// fused score ≤ `next`, the distance of the first candidate not reranked yet, which is below every
// fused score it could reach; 0 when decided. Throws kInvalidArgument for unequal sizes.
int rerank_missing(const std::vector<bool>& mirrored, const std::vector<double>& fused, int k, Chirality chirality,
                   double next);
// Whether they decide the first k answers: rerank_missing is 0.
bool rerank_decided(const std::vector<bool>& mirrored, const std::vector<double>& fused, int k, Chirality chirality,
                    double next);
// The next batch of the rerank: the candidates still missing (rerank_missing, at least 1), at most
// `remaining`. Every one of them could be an answer, and no fewer can decide, so no batch
// matches a candidate the stopping rule would not have needed: the answer is the one of any
// smaller batches (the first k of handedness_order over the reranked prefix cannot change once
// decided), and for kAny with rerank_weight 0 exactly k are matched (docs/design.md §6.8).
int rerank_batch(const std::vector<bool>& mirrored, const std::vector<double>& fused, int k, Chirality chirality,
                 double next, int remaining);

// Retrieve's choices beyond the vector (ServerOptions::retrieval; the evaluation's defaults too),
// chosen on SHREC'07 meshes 1-10 of each class (docs/retrieval.md).
struct RetrievalOptions {
  RetrievalVectorWeights weights;
  int query_expansion = 3;  // nearest stored shapes that vote (expanded_distances); 0: none
  // Of the match's rerank score in the fused score. 0: the matches decide handedness only (the
  // grid on meshes 1-10 put 0, 0.5 and 1 within 0.005 of NN + FT + ST + DCG, 0 first), and
  // Retrieve matches only until k hits of the wanted handedness are known.
  double rerank_weight = 0;
  // The collection-aware re-ranking (collection_reranked_distances over the raw retrieval
  // distances; docs/design.md §6.10). With a method it replaces the query expansion, which is
  // then not applied. kChosenCollectionRerank by default: it won on meshes 1-10 and 1-5 (and on
  // the in-sample queries against the expansion alone, docs/retrieval.md); kNone: the expansion.
  CollectionRerankOptions collection = kChosenCollectionRerank;
  // The query expansion actually applied: 0 with a collection re-rank.
  int effective_query_expansion() const {
    return collection.method == CollectionRerank::kNone ? query_expansion : 0;
  }
};

// The matcher's options of the rerank: MatchOptions' defaults with chirality kAny — those of
// `srd match --chirality any` and of a Match RPC asking only chirality ANY (no dense map: the
// rerank needs the decision and the scores, not the map).
MatchOptions rerank_match_options();

// The query matched once against every candidate with rerank_match_options() (docs/design.md
// §6.6), in parallel, each into its own slot: deterministic. `mirrored`, chirality_margin and
// chirality_frame are that match's kAny decision (the decision score of §4.1, the protrusion
// frame of §4.4 below chirality_frame_margin), whatever chirality the Retrieve asked: SAME and
// MIRROR group the hits by it (core/handedness.hpp). One match, not one per orientation.
std::vector<RerankScore> rerank(const ShapeFeatures& query, const std::vector<const ShapeFeatures*>& candidates,
                                double rerank_distortion_weight);

}  // namespace srd
