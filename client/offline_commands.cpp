// srd info / descriptor / fields: commands on mesh files, no server.

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/commands.hpp"
#include "core/enum_names.hpp"
#include "core/error.hpp"
#include "core/grounded_laplacian.hpp"
#include "core/harmonic.hpp"
#include "core/laplacian.hpp"
#include "core/matcher.hpp"
#include "core/mesh_check.hpp"
#include "core/mesh_io.hpp"
#include "core/shapes.hpp"
#include "core/srd.hpp"
#include "core/stopwatch.hpp"

namespace srd::cli {
namespace {

using json = nlohmann::ordered_json;
void print_json(const json& j) { std::printf("%s\n", j.dump(2).c_str()); }

json report_json(const MeshReport& r) {
  return json{{"input_vertices", r.input_vertices},
              {"input_faces", r.input_faces},
              {"vertices", r.vertices},
              {"faces", r.faces},
              {"area", r.input_area},
              {"components", r.components},
              {"boundary_loops", r.boundary_loops},
              {"euler_characteristic", r.euler_characteristic},
              {"genus", r.genus},
              {"closed", r.closed},
              {"flipped_orientation", r.flipped_orientation},
              {"repairs", r.repairs},
              {"warnings", r.warnings}};
}

// The prepared-mesh ids of a tuple of input vertex ids.
std::array<int, 4> mesh_tuple(const PreparedMesh& prepared, const std::vector<int>& tuple) {
  if (tuple.size() != 4)
    throw invalid_argument("--tuple needs 4 vertex ids a,b,c,d, got " + std::to_string(tuple.size()));
  std::array<int, 4> out{};
  for (int i = 0; i < 4; ++i) out[i] = prepared.to_mesh_vertex(tuple[i]);
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j)
      if (out[i] == out[j])
        throw invalid_argument("tuple vertices " + std::to_string(tuple[i]) + " and " +
                               std::to_string(tuple[j]) + " are the same point");
  return out;
}

// The fields of one tuple: the grounded factorization, the harmonic fields and their pair
// gradients, timed stage by stage.
struct TupleFields {
  std::unique_ptr<GroundedLaplacian> poisson;
  std::unique_ptr<HarmonicFields> harmonic;
  std::unique_ptr<PairGradients> gradients;
  json timings_ms;
};

TupleFields tuple_fields(const Mesh& mesh, const std::array<int, 4>& tuple, const SrdOptions& options) {
  TupleFields out;
  auto start = Clock::now();
  const SparseMatrix L = cotangent_laplacian(mesh);
  out.timings_ms["laplacian"] = ms_since(start);
  start = Clock::now();
  out.poisson = std::make_unique<GroundedLaplacian>(L, tuple[0]);
  out.timings_ms["factorization"] = ms_since(start);
  start = Clock::now();
  out.harmonic = std::make_unique<HarmonicFields>(*out.poisson, std::vector<int>(tuple.begin(), tuple.end()));
  out.timings_ms["harmonic_fields"] = ms_since(start);
  start = Clock::now();
  out.gradients = std::make_unique<PairGradients>(mesh, *out.harmonic, options);
  out.timings_ms["gradients"] = ms_since(start);
  return out;
}

json matrix_row_major(const Eigen::MatrixXd& m) {
  json values = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) values.push_back(m(i, j));
  return values;
}

// Blue (−π) through white (0) to red (π), as the paper's Figure 1(d); faces left out are grey.
Eigen::Matrix<unsigned char, Eigen::Dynamic, 3> angle_colors(const Eigen::VectorXd& theta) {
  Eigen::Matrix<unsigned char, Eigen::Dynamic, 3> colors(theta.size(), 3);
  for (Eigen::Index f = 0; f < theta.size(); ++f) {
    if (std::isnan(theta[f])) {
      colors.row(f) << 128, 128, 128;
      continue;
    }
    const double s = theta[f] / std::numbers::pi;  // [−1, 1]
    const double r = s > 0 ? 1.0 : 1.0 + s, b = s < 0 ? 1.0 : 1.0 - s, g = 1.0 - std::abs(s);
    colors.row(f) << static_cast<unsigned char>(std::lround(255 * r)),
        static_cast<unsigned char>(std::lround(255 * g)),
        static_cast<unsigned char>(std::lround(255 * b));
  }
  return colors;
}

// The prepared mesh back in input coordinates, so that files line up with the input mesh.
Mesh in_input_coordinates(const PreparedMesh& prepared) {
  Mesh out = prepared.mesh;
  out.vertices = (out.vertices / prepared.scale).rowwise() + prepared.centroid.transpose();
  return out;
}

struct TupleArgs {
  std::string mesh;
  std::vector<int> tuple;
  int bins = SrdOptions{}.bins;
  double threshold = SrdOptions{}.gradient_threshold;
  double weight = SrdOptions{}.gradient_weight;
};

void add_tuple_options(CLI::App* cmd, TupleArgs& args) {
  cmd->add_option("MESH", args.mesh, "mesh file (.off, .obj, .ply)")->required();
  cmd->add_option("--tuple", args.tuple, "four 0-based vertex ids of the input file: a,b,c,d")
      ->required()->delimiter(',')->expected(4);
  cmd->add_option("--bins", args.bins, "histogram bins k per angle (even)")->capture_default_str();
  cmd->add_option("--gradient-threshold", args.threshold,
                  "leave out faces whose gradient is below this fraction of the field's median")
      ->capture_default_str();
  cmd->add_option("--gradient-weight", args.weight,
                  kGradientWeightHelp)
      ->capture_default_str();
}

void run_info(const std::string& path) {
  const LoadedMesh loaded = load_mesh_file(path);
  json out = {{"mesh", path}};
  out.update(report_json(loaded.prepared.report));
  out["timings_ms"] = {{"load", loaded.load_ms}, {"prepare", loaded.prepare_ms}};
  print_json(out);
}

void run_descriptor(const TupleArgs& args, const std::string& metric_name) {
  const SrdMetric metric = parse_srd_metric(metric_name);
  const SrdOptions options{.bins = args.bins, .gradient_threshold = args.threshold, .gradient_weight = args.weight};
  validate(options);
  const LoadedMesh loaded = load_mesh_file(args.mesh);
  const std::array<int, 4> tuple = mesh_tuple(loaded.prepared, args.tuple);
  TupleFields fields = tuple_fields(loaded.prepared.mesh, tuple, options);
  auto start = Clock::now();
  const Descriptor d = fields.gradients->descriptor(0, 1, 2, 3);
  fields.timings_ms["descriptor"] = ms_since(start);
  json timings = {{"load", loaded.load_ms}, {"prepare", loaded.prepare_ms}};
  timings.update(fields.timings_ms);
  print_json(json{{"mesh", args.mesh},
                  {"tuple", args.tuple},
                  {"bins", args.bins},
                  {"metric", srd_metric_name(metric)},
                  {"srd", matrix_row_major(d.histogram)},
                  {"sum", d.histogram.sum()},
                  // How far the tuple is from its own mirror image: 0 for a tuple whose
                  // configuration is mirror-symmetric, large for a chiral one.
                  {"distance_to_mirror", descriptor_distance(d.histogram, mirrored_descriptor(d.histogram), metric)},
                  {"faces", loaded.prepared.mesh.num_faces()},
                  {"faces_left_out", d.faces_left_out},
                  {"repairs", loaded.prepared.report.repairs},
                  {"warnings", loaded.prepared.report.warnings},
                  {"timings_ms", timings}});
}

void run_fields(const TupleArgs& args, const std::string& out_path) {
  const SrdOptions options{.bins = args.bins, .gradient_threshold = args.threshold, .gradient_weight = args.weight};
  validate(options);
  const LoadedMesh loaded = load_mesh_file(args.mesh);
  const std::array<int, 4> tuple = mesh_tuple(loaded.prepared, args.tuple);
  const TupleFields fields = tuple_fields(loaded.prepared.mesh, tuple, options);
  // Field 1: A[(a,b),(c,d)]; field 2: A[(a,c),(b,d)] (docs/design.md §3).
  const Eigen::VectorXd theta1 = fields.gradients->angle_field(0, 1, 2, 3);
  const Eigen::VectorXd theta2 = fields.gradients->angle_field(0, 2, 1, 3);
  const Mesh mesh = in_input_coordinates(loaded.prepared);
  const std::filesystem::path first(out_path);
  std::filesystem::path second = first;
  second.replace_filename(first.stem().string() + ".field2" + first.extension().string());
  const std::pair<std::filesystem::path, const Eigen::VectorXd*> outputs[] = {{first, &theta1},
                                                                               {second, &theta2}};
  for (const auto& [path, theta] : outputs) {
    PlyProperties properties;
    properties.face_colors = angle_colors(*theta);
    properties.face_scalars = {{"theta1", theta1}, {"theta2", theta2}};
    write_ply(path.string(), mesh, properties);
  }
  print_json(json{{"mesh", args.mesh},
                  {"tuple", args.tuple},
                  {"field1", {{"pairs", "(a,b),(c,d)"}, {"ply", first.string()}}},
                  {"field2", {{"pairs", "(a,c),(b,d)"}, {"ply", second.string()}}},
                  {"faces", mesh.num_faces()},
                  {"timings_ms", fields.timings_ms}});
}

struct GenerateArgs {
  std::string shape = "humanoid";
  std::string out;
  int subdivisions = 3;
  std::vector<double> pose;  // shoulders, elbows, hips, knees (left, right each), neck
  bool mirror = false;
  double left_arm_scale = 1.0;
};

// The project's ground truth as files: a shape, and for the humanoid its landmark vertex ids.
void run_generate(const GenerateArgs& args) {
  json out = {{"shape", args.shape}, {"out", args.out}};
  Mesh mesh;
  if (args.shape == "humanoid") {
    HumanoidOptions options;
    options.subdivisions = args.subdivisions;
    options.left_arm_scale = args.left_arm_scale;
    if (!args.pose.empty()) {
      if (args.pose.size() != 9)
        throw invalid_argument("--pose needs 9 angles (radians): left/right shoulder, left/right "
                               "elbow, left/right hip, left/right knee, neck; got " +
                               std::to_string(args.pose.size()));
      HumanoidPose& p = options.pose;
      double* fields[] = {&p.left_shoulder, &p.right_shoulder, &p.left_elbow, &p.right_elbow,
                          &p.left_hip, &p.right_hip, &p.left_knee, &p.right_knee, &p.neck};
      for (int i = 0; i < 9; ++i) *fields[i] = args.pose[i];
    }
    Humanoid h = humanoid(options);
    if (args.mirror) h = mirrored(h);
    mesh = h.mesh;
    json landmarks;
    for (int l = 0; l < kNumLandmarks; ++l)
      landmarks[landmark_name(static_cast<Landmark>(l))] = h.landmarks[l];
    out["landmarks"] = landmarks;
  } else if (args.shape == "sphere") {
    mesh = icosphere(args.subdivisions);
  } else if (args.shape == "torus") {
    const int n = 16 << std::max(0, args.subdivisions - 1);
    mesh = torus(2 * n, n);
  } else {
    throw invalid_argument("unknown shape '" + args.shape + "' (humanoid, sphere, torus)");
  }
  if (args.mirror && args.shape != "humanoid") mesh = mirrored(mesh);
  write_ply(args.out, mesh);
  out["vertices"] = mesh.num_vertices();
  out["faces"] = mesh.num_faces();
  print_json(out);
}

}  // namespace

LoadedMesh load_mesh_file(const std::string& path) {
  LoadedMesh out;
  auto start = Clock::now();
  const Mesh input = read_mesh(path);
  out.load_ms = ms_since(start);
  start = Clock::now();
  out.prepared = prepare_mesh(input);
  out.prepare_ms = ms_since(start);
  return out;
}

void write_text(const std::string& path, const std::string& text, std::FILE* otherwise) {
  if (path.empty()) {
    std::fputs(text.c_str(), otherwise);
    return;
  }
  std::ofstream file(path);
  if (!(file << text)) throw invalid_argument("cannot write " + path);
}

void add_offline_commands(CLI::App& app) {
  auto* info = app.add_subcommand("info", "validate a mesh and print what was found and repaired (JSON)");
  auto info_path = std::make_shared<std::string>();
  info->add_option("MESH", *info_path, "mesh file (.off, .obj, .ply)")->required();
  add_json_noop(info);
  info->callback([info_path] { run_info(*info_path); });

  auto* descriptor = app.add_subcommand("descriptor", "the SRD of one 4-tuple of vertices (JSON)");
  auto d_args = std::make_shared<TupleArgs>();
  auto metric = std::make_shared<std::string>(srd_metric_name(MatchOptions{}.metric));
  add_tuple_options(descriptor, *d_args);
  descriptor->add_option("--metric", *metric, "distance for distance_to_mirror: " + enum_choices(kSrdMetricNames))
      ->check(CLI::IsMember(enum_names(kSrdMetricNames)))->capture_default_str();
  add_json_noop(descriptor);
  descriptor->callback([d_args, metric] { run_descriptor(*d_args, *metric); });

  auto* fields = app.add_subcommand("fields", "write the two signed angle fields of a tuple as coloured PLY");
  auto f_args = std::make_shared<TupleArgs>();
  auto out = std::make_shared<std::string>();
  add_tuple_options(fields, *f_args);
  fields->add_option("--out", *out, "PLY for field 1; field 2 goes beside it as NAME.field2.ply")->required();
  add_json_noop(fields);
  fields->callback([f_args, out] { run_fields(*f_args, *out); });

  auto* generate = app.add_subcommand("generate", "write a generated shape (the project's ground truth) as PLY");
  auto g_args = std::make_shared<GenerateArgs>();
  generate->add_option("SHAPE", g_args->shape, "humanoid, sphere or torus")
      ->check(CLI::IsMember({"humanoid", "sphere", "torus"}))->required();
  generate->add_option("--out", g_args->out, "output PLY file")->required();
  generate->add_option("--subdivisions", g_args->subdivisions, "resolution level")->capture_default_str();
  generate->add_option("--pose", g_args->pose,
                       "humanoid joint angles in radians: ls,rs,le,re,lh,rh,lk,rk,neck")->delimiter(',');
  generate->add_flag("--mirror", g_args->mirror, "mirror it (x -> -x); the humanoid's labels swap sides");
  generate->add_option("--left-arm-scale", g_args->left_arm_scale,
                       "humanoid: left arm length / right arm length, in [0.5, 2] (not 1: a chiral body)")
      ->capture_default_str();
  add_json_noop(generate);
  generate->callback([g_args] { run_generate(*g_args); });
}

}  // namespace srd::cli
