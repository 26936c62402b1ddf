#include "core/protrusion_frame.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

namespace srd {
namespace {

// The turns s_ij of one shape's frame over its listed extremes (positions into `extreme`), i < j
// in list order.
std::vector<double> frame_turns(const ShapeFeatures& f, const std::vector<int>& listed, double base_fraction) {
  const Eigen::MatrixXd& d = f.sparse_distances;
  const auto n = static_cast<Eigen::Index>(f.sparse.size());
  Eigen::Index centre = 0;
  double smallest = std::numeric_limits<double>::infinity();
  for (Eigen::Index x = 0; x < n; ++x) {
    double largest = 0;
    for (int e : listed) largest = std::max(largest, d(x, f.extreme[e]));
    if (largest < smallest) smallest = largest, centre = x;
  }
  auto position = [&](Eigen::Index x) -> Eigen::Vector3d { return f.sparse_positions.row(x).transpose(); };
  const Eigen::Vector3d c = position(centre);
  std::vector<Eigen::Vector3d> roots;  // b_e − c
  Eigen::Vector3d mean = c;
  for (int e : listed) {
    const Eigen::Index tip = f.extreme[e];
    const double length = d(centre, tip);
    Eigen::Index base = tip;
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index x = 0; x < n; ++x) {
      const double off = std::abs(d(x, centre) - base_fraction * length) + d(x, centre) + d(x, tip) - length;
      if (off < best) best = off, base = x;
    }
    roots.push_back(position(base) - c);
    mean += position(base);
  }
  mean /= static_cast<double>(roots.size() + 1);
  Eigen::Matrix3d scatter = (c - mean) * (c - mean).transpose();
  for (const Eigen::Vector3d& r : roots) scatter += (r + c - mean) * (r + c - mean).transpose();
  Eigen::Vector3d up = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors().col(0);
  double side = 0;
  for (int e : listed) side += (position(f.extreme[e]) - c).dot(up);
  if (side < 0) up = -up;
  std::vector<double> turns;
  for (size_t i = 0; i < roots.size(); ++i)
    for (size_t j = i + 1; j < roots.size(); ++j) turns.push_back(roots[i].cross(roots[j]).dot(up));
  return turns;
}

}  // namespace

double protrusion_frame_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                                  const std::vector<int>& assignment, double base_fraction) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (source.sparse_positions.rows() != static_cast<Eigen::Index>(source.sparse.size()) ||
      target.sparse_positions.rows() != static_cast<Eigen::Index>(target.sparse.size()) || source.sparse.empty() ||
      target.sparse.empty())
    return kNaN;
  std::vector<int> from, to;
  for (size_t i = 0; i < assignment.size(); ++i)
    if (assignment[i] >= 0) from.push_back(static_cast<int>(i)), to.push_back(assignment[i]);
  if (from.size() < 3) return kNaN;
  const std::vector<double> s = frame_turns(source, from, base_fraction), t = frame_turns(target, to, base_fraction);
  double agree = 0, total = 0;
  for (size_t k = 0; k < s.size(); ++k) agree += s[k] * t[k], total += std::abs(s[k] * t[k]);
  return total > 0 ? agree / total : 0.0;
}

}  // namespace srd
