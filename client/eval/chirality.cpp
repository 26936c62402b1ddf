#include "client/eval/chirality.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <numeric>

#include <tbb/parallel_for.h>

#include "core/handedness.hpp"
#include "core/mesh_io.hpp"
#include "core/protrusion_frame.hpp"
#include "core/retrieval.hpp"
#include "core/shapes.hpp"
#include "core/stopwatch.hpp"

namespace srd::eval {
namespace {

using L = HandLabels;

HumanoidPose chirality_pose(int n) {  // bends of up to ±0.6 rad from sines of n (tests' mixed_set)
  if (n == 0) return {};
  auto bend = [&](int joint) { return 0.6 * std::sin(1.7 * n + 0.9 * joint + 0.3); };
  return {bend(0), bend(1), bend(2), bend(3), bend(4), bend(5), bend(6), bend(7), 0.2 * bend(8)};
}

int nearest_sparse_position(const ShapeFeatures& f, int vertex) {
  Eigen::Index j = 0;
  f.vertex_sparse_distances.row(vertex).minCoeff(&j);
  return static_cast<int>(j);
}

void prepare_hand(const ShrecData& data, int mesh_id, bool mirror, const ChiralityOptions& options,
                  ChiralityShape& s) {
  Mesh input = read_mesh(data.mesh_path(mesh_id));
  if (mirror) input = mirrored(input);
  const PreparedMesh prepared = prepare_mesh(input);
  s.tips = data.label_vertices(mesh_id, prepared, {L::kThumbTip, L::kForeTip, L::kMiddleTip, L::kRingTip, L::kLittleTip});
  const std::vector<int> frame =
      data.label_vertices(mesh_id, prepared, {L::kPalm, L::kLittleJunction, L::kForeJunction, L::kMiddleJunction});
  s.palm = frame[0];
  s.junctions = {frame[1], frame[2], frame[3]};
  s.palm_frame = palm_frame_handedness(prepared.mesh, s.palm, s.tips[0], s.tips[4]);
  s.junction_frame = hand_handedness(prepared.mesh, frame[0], frame[1], frame[2], frame[3]);
  s.handedness = s.junction_frame > 0 ? 1 : -1;
  s.features = options.features_of ? options.features_of(s.name, prepared) : compute_features(prepared, options.features);
  PointSetOptions tip_options;
  tip_options.bins = {options.features.srd.bins};
  s.tip_srds = point_set_data(prepared.mesh, s.tips, tip_options);
  // Which extreme points sit on which tips.
  const ShapeFeatures& f = s.features;
  s.extreme_tip.assign(f.num_extreme(), -1);
  s.tip_distance.assign(s.tips.size(), std::numeric_limits<double>::infinity());
  std::vector<double> extreme_best(f.num_extreme(), std::numeric_limits<double>::infinity());
  for (size_t t = 0; t < s.tips.size(); ++t)
    for (int e = 0; e < f.num_extreme(); ++e) {
      const double d = f.vertex_sparse_distances(s.tips[t], f.extreme[e]);
      s.tip_distance[t] = std::min(s.tip_distance[t], d);
      if (d <= options.tip_radius && d < extreme_best[e]) extreme_best[e] = d, s.extreme_tip[e] = static_cast<int>(t);
    }
  for (int e : protrusion_cycle(f, options.match.chirality_frame_base))
    s.cycle += s.extreme_tip[e] < 0 ? 'w' : "TFMRL"[s.extreme_tip[e]];
  s.tips_found = static_cast<int>(std::count_if(s.tip_distance.begin(), s.tip_distance.end(),
                                                [&](double d) { return d <= options.tip_radius; }));
  s.mesh = prepared.mesh;
}

// How an extreme assignment carries the tips of A onto those of B (ChiralityPair::assignment).
std::string tip_assignment(const ChiralityShape& a, const ChiralityShape& b, const std::vector<int>& assignment) {
  int right = 0, exchanged = 0, known = 0;
  for (size_t i = 0; i < assignment.size() && i < a.extreme_tip.size(); ++i) {
    if (a.extreme_tip[i] < 0 || assignment[i] < 0) continue;
    const int to = b.extreme_tip[assignment[i]];
    ++known;
    right += to == a.extreme_tip[i], exchanged += to == 4 - a.extreme_tip[i];
  }
  if (known < 5) return "other";
  return right == known ? "true" : exchanged == known ? "exchanged" : "other";
}

// tip_assignment of the sign-search candidate with the lowest `score` (same_score: the best
// orientation-preserving, mirror_score: the best orientation-reversing) among the scored ones; ""
// when none is scored.
std::string best_candidate_assignment(const ChiralityShape& a, const ChiralityShape& b, const MatchResult& r,
                                      double MatchCandidate::*score) {
  const MatchCandidate* best = nullptr;
  for (const MatchCandidate& x : r.candidates)
    if (!std::isnan(x.same_score) && (!best || x.*score < best->*score)) best = &x;
  return best ? tip_assignment(a, b, best->extreme_target) : "";
}

}  // namespace

ChiralityRun run_chirality(const ShrecData& data, const ChiralityOptions& options,
                           const std::function<void(const std::string&)>& progress) {
  ChiralityRun run;
  std::vector<int> hands = options.hands;
  if (hands.empty())
    for (int m = 181; m <= 200; ++m) hands.push_back(m);
  for (int m : hands)
    for (bool mirror : {false, true}) {
      ChiralityShape s;
      s.name = std::to_string(m) + (mirror ? "m" : "");
      s.group = "hand", s.base = m, s.mirror = mirror, s.in_sample = m <= options.last_in_sample_hand;
      run.shapes.push_back(std::move(s));
    }
  for (int p = 0; p < options.humanoid_poses; ++p)
    for (bool mirror : {false, true}) {
      ChiralityShape s;
      s.name = "humanoid-" + std::to_string(p) + (mirror ? "m" : "");
      s.group = "humanoid", s.base = p, s.mirror = mirror, s.in_sample = true;
      s.handedness = mirror ? -1 : 1;
      run.shapes.push_back(std::move(s));
    }

  // 1. Features, one task per shape, kept for the run.
  const auto t0 = Clock::now();
  std::mutex lock;
  std::atomic<int> done{0};
  tbb::parallel_for(0, static_cast<int>(run.shapes.size()), [&](int i) {
    const auto start = Clock::now();
    ChiralityShape& s = run.shapes[i];
    if (s.group == "hand") {
      prepare_hand(data, s.base, s.mirror, options, s);
    } else {
      Humanoid h = humanoid({.subdivisions = 2, .pose = chirality_pose(s.base), .left_arm_scale = 1.3});
      if (s.mirror) h = mirrored(h);
      const PreparedMesh prepared = prepare_mesh(h.mesh);
      s.features = options.features_of ? options.features_of(s.name, prepared) : compute_features(prepared, options.features);
      s.mesh = prepared.mesh;
    }
    if (progress) {
      char line[160];
      std::snprintf(line, sizeof line, "[%2d/%zu] %s: %d extreme points, %.2f s", ++done, run.shapes.size(),
                    s.name.c_str(), s.features.num_extreme(), ms_since(start) / 1000);
      std::lock_guard guard(lock);
      progress(line);
    }
  });
  run.feature_seconds = ms_since(t0) / 1000;

  // 2. A kAny match per ordered pair within a group, with the decisions it is compared with.
  for (int a = 0; a < static_cast<int>(run.shapes.size()); ++a)
    for (int b = 0; b < static_cast<int>(run.shapes.size()); ++b)
      if (a != b && run.shapes[a].group == run.shapes[b].group) {
        ChiralityPair pair;
        pair.a = a, pair.b = b, pair.truth = run.shapes[a].handedness != run.shapes[b].handedness;
        run.pairs.push_back(std::move(pair));
      }
  MatchOptions match = options.match;
  match.chirality = Chirality::kAny;
  const Matcher matcher(match);
  const auto t1 = Clock::now();
  tbb::parallel_for(0, static_cast<int>(run.pairs.size()), [&](int p) {
    ChiralityPair& pair = run.pairs[p];
    const ChiralityShape& A = run.shapes[pair.a];
    const ChiralityShape& B = run.shapes[pair.b];
    const MatchResult r = matcher.match(A.features, B.features);
    pair.match_ms = r.timings_ms.at("total");
    pair.mirrored = r.srd_decided && r.chosen_candidate().mirrored;
    pair.margin = r.chirality_margin;
    const int tuples = std::min(A.features.num_extreme(), B.features.num_extreme());
    pair.similarity = r.srd_decided ? r.cost / tuples : std::numeric_limits<double>::infinity();
    pair.tips_found_a = A.tips_found, pair.tips_found_b = B.tips_found;
    pair.frame = r.chirality_frame;
    // What Retrieve's rerank decides (core/retrieval.cpp: one match with the server's
    // rerank_match_options(), whatever this run's --chirality-* options), run on its own: with the
    // defaults it must equal `mirrored` above.
    pair.rerank_mirrored = rerank(A.features, {&B.features}, options.rerank_distortion_weight)[0].mirrored;
    if (A.group != "hand") return;
    if (r.srd_decided) {
      pair.assignment = tip_assignment(A, B, r.extreme_assignment);
      pair.same_assignment = best_candidate_assignment(A, B, r, &MatchCandidate::same_score);
      pair.mirror_assignment = best_candidate_assignment(A, B, r, &MatchCandidate::mirror_score);
      if (!r.chirality_frame_assignment.empty()) pair.frame_assignment = tip_assignment(A, B, r.chirality_frame_assignment);
    }
    const int k = options.features.srd.bins;
    const std::vector<int> identity = {0, 1, 2, 3, 4};
    const double same = srd_assignment_cost(A.tip_srds.srds.at(k), B.tip_srds.srds.at(k), identity, match.metric,
                                            Chirality::kSame);
    const double mirror = srd_assignment_cost(A.tip_srds.srds.at(k), B.tip_srds.srds.at(k), identity, match.metric,
                                              Chirality::kMirror);
    pair.tips_mirrored = mirror < same;
    pair.tips_margin = (same - mirror) / (same + mirror);
    // The palm frame (the junctions') through the sparse map.
    auto image = [&](int vertex) { return r.sparse[nearest_sparse_position(A.features, vertex)].second; };
    const double mapped = hand_handedness(B.mesh, image(A.palm), image(A.junctions[0]), image(A.junctions[1]),
                                          image(A.junctions[2]));
    pair.palm_mirrored = A.junction_frame * mapped < 0;
  });
  run.match_seconds = ms_since(t1) / 1000;
  return run;
}

ChiralitySummary summarise(const ChiralityRun& run, const std::function<bool(const ChiralityShape&)>& query,
                           const std::function<bool(const ChiralityShape&)>& target) {
  ChiralitySummary out;
  int right = 0, tips_right = 0, palm_right = 0, rerank_right = 0;
  std::vector<std::vector<const ChiralityPair*>> by_query(run.shapes.size());
  for (const ChiralityPair& p : run.pairs) {
    if (!query(run.shapes[p.a]) || !target(run.shapes[p.b])) continue;
    ++out.pairs;
    out.frame_decided += !std::isnan(p.frame);
    if (p.assignment == "true") ++out.assignment_true, out.right_given_true += p.mirrored == p.truth;
    else if (p.assignment == "exchanged") ++out.assignment_exchanged;
    else if (!p.assignment.empty()) ++out.assignment_other;
    rerank_right += p.rerank_mirrored == p.truth;
    right += p.mirrored == p.truth, tips_right += p.tips_mirrored == p.truth, palm_right += p.palm_mirrored == p.truth;
    by_query[p.a].push_back(&p);
  }
  if (out.pairs == 0) return out;
  out.accuracy = static_cast<double>(right) / out.pairs;
  out.tips_accuracy = static_cast<double>(tips_right) / out.pairs;
  out.palm_accuracy = static_cast<double>(palm_right) / out.pairs;
  out.rerank_accuracy = static_cast<double>(rerank_right) / out.pairs;
  double auc_sum = 0;
  for (size_t q = 0; q < by_query.size(); ++q) {
    const auto& others = by_query[q];
    if (others.empty()) continue;
    std::vector<bool> mirrored;
    std::vector<double> score, margin;
    for (const ChiralityPair* p : others)
      mirrored.push_back(p->mirrored), score.push_back(p->similarity), margin.push_back(p->margin);
    const std::vector<int> order = handedness_order(mirrored, score, margin, Chirality::kSame);
    std::vector<int> position(order.size());
    for (size_t i = 0; i < order.size(); ++i) position[order[i]] = static_cast<int>(i);
    long ordered = 0, total = 0;
    int own = -1, worst_same = -1;
    for (size_t i = 0; i < others.size(); ++i) {
      const ChiralityShape& t = run.shapes[others[i]->b];
      if (t.base == run.shapes[q].base && t.mirror != run.shapes[q].mirror) own = position[i];
      if (others[i]->truth) continue;
      worst_same = std::max(worst_same, position[i]);
      for (size_t j = 0; j < others.size(); ++j)
        if (others[j]->truth) ++total, ordered += position[i] < position[j];
    }
    ++out.queries;
    auc_sum += total > 0 ? static_cast<double>(ordered) / total : 1.0;
    out.own_mirror_below += own > worst_same;
  }
  out.auc = auc_sum / out.queries;
  return out;
}

}  // namespace srd::eval
