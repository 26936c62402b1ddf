#include "core/assignment.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <numeric>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "core/error.hpp"

namespace srd {
namespace {

double total_cost(const Eigen::MatrixXd& cost, const std::vector<int>& assignment) {
  double total = 0;
  for (size_t i = 0; i < assignment.size(); ++i) total += cost(static_cast<Eigen::Index>(i), assignment[i]);
  return total;
}

// The minimum over every injective row → column map: the first rows() entries of every
// permutation of the columns (each map is visited (cols − rows)! times, harmless at this size).
double brute_force_minimum(const Eigen::MatrixXd& cost) {
  std::vector<int> columns(static_cast<size_t>(cost.cols()));
  std::iota(columns.begin(), columns.end(), 0);
  double best = std::numeric_limits<double>::infinity();
  do {
    double total = 0;
    for (Eigen::Index i = 0; i < cost.rows(); ++i) total += cost(i, columns[static_cast<size_t>(i)]);
    best = std::min(best, total);
  } while (std::next_permutation(columns.begin(), columns.end()));
  return best;
}

void expect_injective(const std::vector<int>& assignment, Eigen::Index cols) {
  std::set<int> seen;
  for (const int j : assignment) {
    EXPECT_GE(j, 0);
    EXPECT_LT(j, cols);
    EXPECT_TRUE(seen.insert(j).second) << "column " << j << " assigned twice";
  }
}

void expect_optimal_on_random(int rows, int cols, int trials, bool integer_costs) {
  std::mt19937 rng(1234 + 100 * rows + cols);
  std::uniform_real_distribution<double> real(-1.0, 3.0);
  std::uniform_int_distribution<int> small_int(0, 3);  // many ties, many optimal assignments
  for (int trial = 0; trial < trials; ++trial) {
    Eigen::MatrixXd cost(rows, cols);
    for (Eigen::Index j = 0; j < cost.cols(); ++j)
      for (Eigen::Index i = 0; i < cost.rows(); ++i)
        cost(i, j) = integer_costs ? small_int(rng) : real(rng);
    const std::vector<int> assignment = min_cost_assignment(cost);
    ASSERT_EQ(assignment.size(), static_cast<size_t>(rows));
    expect_injective(assignment, cols);
    // Integer costs: exact. Real costs: sums of ≤ 7 terms in different orders, rounding only.
    EXPECT_NEAR(total_cost(cost, assignment), brute_force_minimum(cost), 1e-12)
        << rows << " x " << cols << " trial " << trial << "\n" << cost;
  }
}

TEST(MinCostAssignment, MatchesBruteForceOnRandomSquare) {
  for (int n = 1; n <= 7; ++n) expect_optimal_on_random(n, n, 40, false);
}

TEST(MinCostAssignment, MatchesBruteForceOnRandomRectangular) {
  expect_optimal_on_random(3, 5, 200, false);
  expect_optimal_on_random(2, 6, 100, false);
  expect_optimal_on_random(4, 7, 50, false);
  expect_optimal_on_random(1, 4, 50, false);
}

TEST(MinCostAssignment, MatchesBruteForceWithTies) {
  expect_optimal_on_random(5, 5, 100, true);
  expect_optimal_on_random(3, 5, 100, true);
}

TEST(MinCostAssignment, NegativeCostsAndEmpty) {
  Eigen::MatrixXd cost(2, 3);
  cost << -5, -1, -9,
          -7, -2, -8;
  EXPECT_EQ(min_cost_assignment(cost), (std::vector<int>{2, 0}));  // −9 − 7 = −16, unique
  EXPECT_TRUE(min_cost_assignment(Eigen::MatrixXd(0, 4)).empty());
}

// 100 × 100 with a known optimum: cost(i, j) = (x_i − y_j)² is strictly convex in x − y, so for
// distinct points the unique optimum pairs the k-th smallest x with the k-th smallest y.
TEST(MinCostAssignment, LargeSquareHasPlantedSortedOptimum) {
  constexpr int n = 100;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<double> x(n), y(n);
  for (auto& value : x) value = uniform(rng);
  for (auto& value : y) value = uniform(rng);
  Eigen::MatrixXd cost(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) cost(i, j) = (x[static_cast<size_t>(i)] - y[static_cast<size_t>(j)]) *
                                             (x[static_cast<size_t>(i)] - y[static_cast<size_t>(j)]);
  const auto start = std::chrono::steady_clock::now();
  const std::vector<int> assignment = min_cost_assignment(cost);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::cout << "100 x 100 assignment: " << ms << " ms\n";  // measured 0.3-0.6 ms, Release, one core
  expect_injective(assignment, n);

  std::vector<int> x_order(n), y_order(n);
  std::iota(x_order.begin(), x_order.end(), 0);
  std::iota(y_order.begin(), y_order.end(), 0);
  std::sort(x_order.begin(), x_order.end(), [&](int a, int b) { return x[static_cast<size_t>(a)] < x[static_cast<size_t>(b)]; });
  std::sort(y_order.begin(), y_order.end(), [&](int a, int b) { return y[static_cast<size_t>(a)] < y[static_cast<size_t>(b)]; });
  for (int k = 0; k < n; ++k)
    EXPECT_EQ(assignment[static_cast<size_t>(x_order[static_cast<size_t>(k)])], y_order[static_cast<size_t>(k)]) << "rank " << k;
}

// 100 × 130 random: no exchange of two rows' columns, and no move of a row to a free column,
// lowers the total (necessary conditions of optimality that a wrong augmentation breaks).
TEST(MinCostAssignment, LargeRectangularIsLocallyOptimal) {
  constexpr int rows = 100, cols = 130;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  Eigen::MatrixXd cost(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j)
    for (Eigen::Index i = 0; i < rows; ++i) cost(i, j) = uniform(rng);
  const std::vector<int> a = min_cost_assignment(cost);
  expect_injective(a, cols);
  std::vector<bool> taken(cols, false);
  for (const int j : a) taken[static_cast<size_t>(j)] = true;
  for (int i = 0; i < rows; ++i) {
    const double own = cost(i, a[static_cast<size_t>(i)]);
    for (int k = i + 1; k < rows; ++k)
      EXPECT_LE(own + cost(k, a[static_cast<size_t>(k)]),
                cost(i, a[static_cast<size_t>(k)]) + cost(k, a[static_cast<size_t>(i)]) + 1e-12);
    for (int j = 0; j < cols; ++j)
      if (!taken[static_cast<size_t>(j)]) {
        EXPECT_LE(own, cost(i, j) + 1e-12);
      }
  }
}

TEST(MinCostAssignment, RejectsMoreRowsThanColumnsAndNonFiniteCosts) {
  auto expect_invalid = [](const Eigen::MatrixXd& cost) {
    try {
      min_cost_assignment(cost);
      ADD_FAILURE() << "no error for\n" << cost;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kInvalidArgument) << e.what();
    }
  };
  expect_invalid(Eigen::MatrixXd::Zero(3, 2));
  Eigen::MatrixXd cost = Eigen::MatrixXd::Zero(2, 2);
  cost(1, 0) = std::numeric_limits<double>::quiet_NaN();
  expect_invalid(cost);
  cost(1, 0) = std::numeric_limits<double>::infinity();
  expect_invalid(cost);
}

}  // namespace
}  // namespace srd
