#include "core/protrusion_frame.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Eigenvalues>

namespace srd {
namespace {

// The sparse point nearest the geodesic from sparse point `from` to sparse point `to` at `fraction`
// of its length (fraction 0: `from` itself).
Eigen::Index point_along(const ShapeFeatures& f, Eigen::Index from, Eigen::Index to, double fraction) {
  const Eigen::MatrixXd& d = f.sparse_distances;
  const double length = d(from, to);
  Eigen::Index at = to;
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index x = 0; x < d.rows(); ++x) {
    const double off = std::abs(d(x, from) - fraction * length) + d(x, from) + d(x, to) - length;
    if (off < best) best = off, at = x;
  }
  return at;
}

// The turns s_ij of one shape's frame over its listed extremes, i < j in list order.
std::vector<double> frame_turns(const ShapeFeatures& f, const std::vector<int>& listed, double base_fraction,
                                double side_fraction) {
  const ProtrusionFrame frame = protrusion_frame(f, listed, base_fraction, side_fraction);
  std::vector<double> turns;
  for (size_t i = 0; i < frame.roots.size(); ++i)
    for (size_t j = i + 1; j < frame.roots.size(); ++j)
      turns.push_back(frame.roots[i].cross(frame.roots[j]).dot(frame.up));
  return turns;
}

bool has_positions(const ShapeFeatures& f) {
  return !f.sparse.empty() && f.sparse_positions.rows() == static_cast<Eigen::Index>(f.sparse.size());
}

}  // namespace

ProtrusionFrame protrusion_frame(const ShapeFeatures& f, const std::vector<int>& listed, double base_fraction,
                                 double side_fraction) {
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
  ProtrusionFrame out;
  out.centre = centre;
  Eigen::Vector3d mean = c;
  for (int e : listed) {
    const Eigen::Index base = point_along(f, centre, f.extreme[e], base_fraction);
    out.roots.push_back(position(base) - c);
    mean += position(base);
  }
  mean /= static_cast<double>(out.roots.size() + 1);
  Eigen::Matrix3d scatter = (c - mean) * (c - mean).transpose();
  for (const Eigen::Vector3d& r : out.roots) scatter += (r + c - mean) * (r + c - mean).transpose();
  out.up = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors().col(0);
  double side = 0;
  for (int e : listed) {
    const Eigen::Index tip = f.extreme[e];
    const Eigen::Index from = side_fraction > 0 ? point_along(f, centre, tip, side_fraction) : centre;
    side += (position(tip) - position(from)).dot(out.up);
  }
  if (side < 0) out.up = -out.up;
  return out;
}

std::vector<int> protrusion_cycle(const ShapeFeatures& features, double base_fraction) {
  if (!has_positions(features) || features.num_extreme() < 3) return {};
  std::vector<int> all(features.num_extreme());
  std::iota(all.begin(), all.end(), 0);
  const ProtrusionFrame frame = protrusion_frame(features, all, base_fraction, 0.0);
  const Eigen::Vector3d e1 = frame.up.unitOrthogonal(), e2 = frame.up.cross(e1);
  std::vector<double> angle;
  for (const Eigen::Vector3d& r : frame.roots) angle.push_back(std::atan2(r.dot(e2), r.dot(e1)));
  std::stable_sort(all.begin(), all.end(), [&](int a, int b) { return angle[a] < angle[b]; });
  return all;
}

std::vector<CyclicAssignment> cyclic_order_assignments(const ShapeFeatures& source, const ShapeFeatures& target,
                                                       const std::vector<int>& assignment, double base_fraction) {
  std::vector<int> cs = protrusion_cycle(source, base_fraction), ct = protrusion_cycle(target, base_fraction);
  if (cs.empty() || ct.empty()) return {};
  std::vector<char> hit(target.num_extreme(), 0);
  for (int t : assignment)
    if (t >= 0 && t < target.num_extreme()) hit[t] = 1;
  std::erase_if(cs, [&](int e) { return e >= static_cast<int>(assignment.size()) || assignment[e] < 0; });
  std::erase_if(ct, [&](int e) { return !hit[e]; });
  const int m = static_cast<int>(cs.size());
  if (m < 3 || cs.size() != ct.size()) return {};
  std::vector<CyclicAssignment> out;
  for (int reverses = 0; reverses < 2; ++reverses)
    for (int shift = 0; shift < m; ++shift) {
      CyclicAssignment a{std::vector<int>(source.num_extreme(), -1), reverses == 1};
      for (int i = 0; i < m; ++i) a.assignment[cs[i]] = ct[((reverses ? shift - i : shift + i) % m + m) % m];
      out.push_back(std::move(a));
    }
  return out;
}

double protrusion_frame_agreement(const ShapeFeatures& source, const ShapeFeatures& target,
                                  const std::vector<int>& assignment, double base_fraction, double side_fraction) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (!has_positions(source) || !has_positions(target)) return kNaN;
  std::vector<int> from, to;
  for (size_t i = 0; i < assignment.size(); ++i)
    if (assignment[i] >= 0) from.push_back(static_cast<int>(i)), to.push_back(assignment[i]);
  if (from.size() < 3) return kNaN;
  const std::vector<double> s = frame_turns(source, from, base_fraction, side_fraction),
                            t = frame_turns(target, to, base_fraction, side_fraction);
  double agree = 0, total = 0;
  for (size_t k = 0; k < s.size(); ++k) agree += s[k] * t[k], total += std::abs(s[k] * t[k]);
  return total > 0 ? agree / total : 0.0;
}

}  // namespace srd
