#include "client/eval/klf11.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.hpp"

namespace srd::eval {
namespace {

double fraction_within(const std::vector<double>& errors, double x) {
  if (errors.empty()) return 0.0;
  return static_cast<double>(std::count_if(errors.begin(), errors.end(), [&](double e) { return e <= x; })) /
         errors.size();
}

}  // namespace

PairErrors pair_errors(const std::vector<int>& dense, const std::vector<int>& source_labels,
                       const Eigen::MatrixXd& target_label_distances, const std::vector<int>& symmetric_label) {
  const int n = static_cast<int>(std::min<Eigen::Index>(source_labels.size(), target_label_distances.cols()));
  if (static_cast<int>(symmetric_label.size()) < n)
    throw invalid_argument("KLF11: " + std::to_string(symmetric_label.size()) + " symmetric labels for " +
                           std::to_string(n) + " labels");
  for (int l = 0; l < n; ++l)
    if (symmetric_label[l] < 0 || symmetric_label[l] >= target_label_distances.cols())
      throw invalid_argument("KLF11: label " + std::to_string(l) + " has symmetric label " +
                             std::to_string(symmetric_label[l]) + " of " + std::to_string(target_label_distances.cols()));
  PairErrors out;
  for (int l = 0; l < n; ++l) {
    if (source_labels[l] < 0 || source_labels[l] >= static_cast<int>(dense.size()))
      throw invalid_argument("KLF11: label " + std::to_string(l) + " at source vertex " +
                             std::to_string(source_labels[l]) + ", the map has " + std::to_string(dense.size()));
    const int image = dense[source_labels[l]];
    if (image < 0 || image >= target_label_distances.rows())
      throw invalid_argument("KLF11: label " + std::to_string(l) + " maps to target vertex " + std::to_string(image) +
                             ", the target has " + std::to_string(target_label_distances.rows()));
    out.errors.push_back(target_label_distances(image, l));
    out.mean_error += target_label_distances(image, l);
    out.mean_symmetric_error += target_label_distances(image, symmetric_label[l]);
  }
  out.mean_error /= n;
  out.mean_symmetric_error /= n;
  out.flipped = out.mean_symmetric_error < out.mean_error;
  return out;
}

ErrorCurve error_curve(const std::vector<double>& errors) {
  ErrorCurve curve;
  const int steps = static_cast<int>(std::lround(kCurveMax / kCurveStep));
  for (int i = 0; i <= steps; ++i) {
    const double x = i * kCurveStep;
    curve.x.push_back(x);
    curve.fraction.push_back(fraction_within(errors, x + 1e-12));  // x itself counts despite rounding
  }
  return curve;
}

Klf11Summary klf11_summary(const std::vector<double>& errors, int pairs, int flipped_pairs,
                           const std::vector<double>& seconds_per_pair) {
  Klf11Summary s;
  s.pairs = pairs;
  s.points = static_cast<int>(errors.size());
  s.within_010 = fraction_within(errors, 0.10);
  s.within_025 = fraction_within(errors, 0.25);
  for (double e : errors) s.mean_error += e;
  s.mean_error /= std::max<size_t>(1, errors.size());
  s.flipped_pairs = flipped_pairs;
  s.median_seconds_per_pair = median_of(seconds_per_pair);
  s.curve = error_curve(errors);
  return s;
}

double median_of(std::vector<double> values) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t h = values.size() / 2;
  return values.size() % 2 ? values[h] : 0.5 * (values[h - 1] + values[h]);
}

}  // namespace srd::eval
