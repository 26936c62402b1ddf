#pragma once
// Minimum-cost assignment (the linear assignment problem) for the matcher (docs/design.md §4): source
// extreme points to target extreme points by embedding distance, and sparse points one-to-one.

#include <vector>

#include <Eigen/Core>

namespace srd {

// For a rows × cols cost matrix with rows ≤ cols: assignment[i] is the column of row i, all
// columns distinct, Σ_i cost(i, assignment[i]) minimal. Shortest augmenting paths with dual
// potentials (Kuhn-Munkres in the form of Jonker and Volgenant): one augmentation per row, each
// an O(rows · cols) Dijkstra-like scan, O(rows² · cols) in all.
//
// Deterministic: every choice among equal reduced costs goes to the lowest column index, so the
// same matrix always yields the same assignment. When several assignments are optimal that rule
// fixes which one is returned; it is not promised to be the lexicographically smallest.
// A 0 × cols matrix yields an empty assignment. Throws srd::Error kInvalidArgument when
// rows > cols (transpose the problem) or an entry is NaN or infinite (forbid a pair with a
// large finite cost instead).
std::vector<int> min_cost_assignment(const Eigen::MatrixXd& cost);

}  // namespace srd
