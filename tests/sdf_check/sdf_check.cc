// sdf_check FILE: load an SDFormat world or model file with libsdformat (sdf::Root::Load) and print what it
// read as one JSON object on stdout:
//   {"file", "errors": [text...], "worlds": [{"name", "models": [MODEL...]}], "model": MODEL | null}
//   MODEL = {"name", "static", "pose", "links": [{"name", "pose", "mass"}],
//            "joints": [{"name", "type", "parent", "child", "axis", "lower", "upper", "effort", "velocity"}],
//            "frames": [{"name", "attached_to", "pose"}], "models": [MODEL...]}
// Poses are [x, y, z, qw, qx, qy, qz] as libsdformat resolves them (frame semantics): a model's in the
// world (its parent's frame when nested), links' and frames' in their model's frame; a joint's axis is in
// the model's frame ([] for a joint without one); a number libsdformat holds infinite (no limit) is null. Nested and included models are listed recursively.
// model:// URIs resolve through SDF_PATH (libsdformat's own variable) and GAZEBO_MODEL_PATH (Gazebo
// classic's), colon-separated folders. Warnings, unrecognised and deprecated elements are errors. After a
// clean load the checks of `gz sdf -k` (libsdformat's cmdCheck) run too: canonical links, joint
// parent/child names, frame graphs, unique sibling names. Errors also go to stderr, one a line.
// Exit status: 0 when there is no error, 1 otherwise, 2 on a usage error.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <sdf/Frame.hh>
#include <sdf/Joint.hh>
#include <sdf/JointAxis.hh>
#include <sdf/Link.hh>
#include <sdf/Model.hh>
#include <sdf/ParserConfig.hh>
#include <sdf/Root.hh>
#include <sdf/SemanticPose.hh>
#include <sdf/World.hh>
#include <sdf/parser.hh>

namespace {

std::vector<std::string> g_errors;

// (not "quoted": std::quoted would be found for a non-const std::string argument)
std::string json_text(const std::string &text) {
  std::ostringstream out;
  out << '"';
  for (unsigned char c : text) {
    if (c == '"' || c == '\\') {
      out << '\\' << c;
    } else if (c < 0x20) {
      static const char hex[] = "0123456789abcdef";
      out << "\\u00" << hex[c >> 4] << hex[c & 15];
    } else {
      out << c;
    }
  }
  out << '"';
  return out.str();
}

std::string number(double v) {
  if (!std::isfinite(v)) return "null";  // no limit
  std::ostringstream out;
  out << std::setprecision(17) << v;
  return out.str();
}

std::string pose_json(const ignition::math::Pose3d &p) {
  const auto &t = p.Pos();
  const auto &q = p.Rot();
  return "[" + number(t.X()) + ", " + number(t.Y()) + ", " + number(t.Z()) + ", " + number(q.W()) + ", " +
         number(q.X()) + ", " + number(q.Y()) + ", " + number(q.Z()) + "]";
}

void keep(const sdf::Errors &errors) {
  for (const auto &e : errors) g_errors.push_back(e.Message());
}

std::string resolved(const sdf::SemanticPose &semantic, const std::string &to) {
  ignition::math::Pose3d pose;
  keep(semantic.Resolve(pose, to));
  return pose_json(pose);
}

const char *joint_type(sdf::JointType t) {
  switch (t) {
    case sdf::JointType::BALL: return "ball";
    case sdf::JointType::CONTINUOUS: return "continuous";
    case sdf::JointType::FIXED: return "fixed";
    case sdf::JointType::GEARBOX: return "gearbox";
    case sdf::JointType::PRISMATIC: return "prismatic";
    case sdf::JointType::REVOLUTE: return "revolute";
    case sdf::JointType::REVOLUTE2: return "revolute2";
    case sdf::JointType::SCREW: return "screw";
    case sdf::JointType::UNIVERSAL: return "universal";
    default: return "invalid";
  }
}

std::string joint_json(const sdf::Joint &joint) {
  std::ostringstream out;
  out << "{\"name\": " << json_text(joint.Name()) << ", \"type\": " << json_text(joint_type(joint.Type()))
      << ", \"parent\": " << json_text(joint.ParentLinkName()) << ", \"child\": " << json_text(joint.ChildLinkName());
  const sdf::JointAxis *axis = joint.Axis(0);
  if (axis != nullptr) {
    ignition::math::Vector3d xyz;
    keep(axis->ResolveXyz(xyz, "__model__"));
    out << ", \"axis\": [" << number(xyz.X()) << ", " << number(xyz.Y()) << ", " << number(xyz.Z()) << "]"
        << ", \"lower\": " << number(axis->Lower()) << ", \"upper\": " << number(axis->Upper())
        << ", \"effort\": " << number(axis->Effort()) << ", \"velocity\": " << number(axis->MaxVelocity());
  } else {
    out << ", \"axis\": []";
  }
  out << "}";
  return out.str();
}

std::string model_json(const sdf::Model &model) {
  std::ostringstream out;
  out << "{\"name\": " << json_text(model.Name()) << ", \"static\": " << (model.Static() ? "true" : "false")
      << ", \"pose\": " << resolved(model.SemanticPose(), "") << ", \"links\": [";
  for (uint64_t i = 0; i < model.LinkCount(); ++i) {
    const sdf::Link *link = model.LinkByIndex(i);
    out << (i ? ", " : "") << "{\"name\": " << json_text(link->Name())
        << ", \"pose\": " << resolved(link->SemanticPose(), "__model__")
        << ", \"mass\": " << number(link->Inertial().MassMatrix().Mass()) << "}";
  }
  out << "], \"joints\": [";
  for (uint64_t i = 0; i < model.JointCount(); ++i) out << (i ? ", " : "") << joint_json(*model.JointByIndex(i));
  out << "], \"frames\": [";
  for (uint64_t i = 0; i < model.FrameCount(); ++i) {
    const sdf::Frame *frame = model.FrameByIndex(i);
    out << (i ? ", " : "") << "{\"name\": " << json_text(frame->Name())
        << ", \"attached_to\": " << json_text(frame->AttachedTo())
        << ", \"pose\": " << resolved(frame->SemanticPose(), "__model__") << "}";
  }
  out << "], \"models\": [";
  for (uint64_t i = 0; i < model.ModelCount(); ++i) out << (i ? ", " : "") << model_json(*model.ModelByIndex(i));
  out << "]}";
  return out.str();
}

void add_paths(sdf::ParserConfig &config, const char *variable) {
  const char *value = std::getenv(variable);
  if (value == nullptr) return;
  std::stringstream paths(value);
  std::string dir;
  while (std::getline(paths, dir, ':')) {
    if (!dir.empty()) config.AddURIPath("model://", dir);
  }
}

}  // namespace

int main(int argc, char **argv) {
  if (argc != 2) {
    std::cerr << "usage: sdf_check FILE\n";
    return 2;
  }
  sdf::ParserConfig config;
  add_paths(config, "SDF_PATH");
  add_paths(config, "GAZEBO_MODEL_PATH");
  config.SetWarningsPolicy(sdf::EnforcementPolicy::ERR);
  config.SetUnrecognizedElementsPolicy(sdf::EnforcementPolicy::ERR);
  config.SetDeprecatedElementsPolicy(sdf::EnforcementPolicy::ERR);

  sdf::Root root;
  keep(root.Load(argv[1], config));
  if (g_errors.empty()) {
    // each of these prints its details to stderr; sibling names must be unique, except plugins' (a
    // plugin's name is its class name)
    if (!sdf::checkCanonicalLinkNames(&root)) g_errors.push_back("bad canonical link names");
    sdf::Errors joint_errors;
    sdf::checkJointParentChildNames(&root, joint_errors);
    keep(joint_errors);
    if (!sdf::checkFrameAttachedToGraph(&root)) g_errors.push_back("bad frame attached-to graph");
    if (!sdf::checkPoseRelativeToGraph(&root)) g_errors.push_back("bad pose relative-to graph");
    if (!sdf::recursiveSiblingUniqueNames(root.Element())) g_errors.push_back("non-unique sibling names");
  }

  std::ostringstream body;
  body << "\"worlds\": [";
  for (uint64_t w = 0; w < root.WorldCount(); ++w) {
    const sdf::World *world = root.WorldByIndex(w);
    body << (w ? ", " : "") << "{\"name\": " << json_text(world->Name()) << ", \"models\": [";
    for (uint64_t m = 0; m < world->ModelCount(); ++m) body << (m ? ", " : "") << model_json(*world->ModelByIndex(m));
    body << "]}";
  }
  body << "], \"model\": " << (root.Model() ? model_json(*root.Model()) : "null");

  for (const auto &e : g_errors) std::cerr << "error: " << e << "\n";
  std::cout << "{\"file\": " << json_text(argv[1]) << ", \"errors\": [";
  for (size_t i = 0; i < g_errors.size(); ++i) std::cout << (i ? ", " : "") << json_text(g_errors[i]);
  std::cout << "], " << body.str() << "}\n";
  return g_errors.empty() ? 0 : 1;
}
