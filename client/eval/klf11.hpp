#pragma once
// The KLF11 correspondence protocol (Kim, Lipman, Funkhouser, "Blended intrinsic maps", 2011;
// docs/design.md §5) on the BIM pairs: a map's error at a labelled source point is the geodesic distance
// on the target (area 1) from the image of the point to the target's point of the same label.
// A pair is flipped when the images lie closer, on average, to the labels' symmetric partners
// (left for right) than to the labels themselves. Over a class the summary is the fraction of
// labelled points within x, for x in [0, kCurveMax], the mean error and the flipped pairs —
// the table of srd eval correspondence (client/eval_commands.cpp) and of BIM's own results.

#include <vector>

#include <Eigen/Core>

namespace srd::eval {

// The errors of one map at every label both shapes have.
struct PairErrors {
  std::vector<double> errors;  // per label
  double mean_error = 0, mean_symmetric_error = 0;
  bool flipped = false;  // mean_symmetric_error < mean_error
};

// `dense[v]`: the target vertex of source vertex v; `source_labels`: the source vertex of each
// label; `target_label_distances` V_target × labels: the geodesic distance from each target
// label; `symmetric_label[l]`: the label symmetric to l (itself when none). Labels are counted up
// to the fewer of the two shapes'. Throws kInvalidArgument for a label vertex outside the map, an
// image outside the target, or a symmetric label missing or out of range.
PairErrors pair_errors(const std::vector<int>& dense, const std::vector<int>& source_labels,
                       const Eigen::MatrixXd& target_label_distances, const std::vector<int>& symmetric_label);

inline constexpr double kCurveMax = 0.25, kCurveStep = 0.005;

// The fraction of errors ≤ x at x = 0, kCurveStep, …, kCurveMax (the paper's Figure 7).
struct ErrorCurve {
  std::vector<double> x, fraction;
};
ErrorCurve error_curve(const std::vector<double>& errors);

struct Klf11Summary {
  int pairs = 0;
  int points = 0;  // errors summarised: labels over all pairs
  double within_010 = 0, within_025 = 0;  // fraction of errors ≤ 0.10 and ≤ 0.25
  double mean_error = 0;
  int flipped_pairs = 0;
  double median_seconds_per_pair = 0;
  ErrorCurve curve;
};

// The summary of a class: every pair's errors in one list, `pairs` and `flipped_pairs` as
// counted by the caller, and the time of each pair (median taken).
Klf11Summary klf11_summary(const std::vector<double>& errors, int pairs, int flipped_pairs,
                           const std::vector<double>& seconds_per_pair);

// The median (the mean of the middle two for an even count), 0 for none.
double median_of(std::vector<double> values);

}  // namespace srd::eval
