#include "sim/object_catalog.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "base/status_macros.h"
#include "objects/object_catalog.h"
#include "sim/default_scene.h"

namespace neuropose::sim {
namespace {

constexpr double kDegree = M_PI / 180;

// Every attitude, at the depths and rates `like` uses.
OperatingEnvelope AnyAttitude(const RandomMotionOptions& like, const std::string& what) {
  OperatingEnvelope envelope{.name = "any-attitude",
                             .description = absl::StrCat("attitudes uniform over SO(3), ", what),
                             .source = "this project's choice: the widest test of a model",
                             .motion = like};
  envelope.motion.start_attitudes.clear();
  envelope.motion.upright_axis.reset();
  return envelope;
}

std::vector<OperatingEnvelope> EnvelopesOf(const std::string& name,
                                           std::vector<Eigen::Matrix3d> annotated) {
  std::vector<OperatingEnvelope> envelopes;
  if (name == "builtin") {
    RandomMotionOptions motion;  // 4.5-7 m, up to 2 rad/s and 1 m/s
    envelopes.push_back(AnyAttitude(motion, "4.5-7 m, up to 2 rad/s"));
  } else if (name == "fresh") {
    OperatingEnvelope annotated_envelope{
        .name = "fresh-annotated",
        .description =
            "within 30 deg of one of FRESH's 273 annotated attitudes, 600-750 mm, up "
            "to 1 rad/s and 60 mm/s",
        .source = "FRESH's satty-4-far annotations (poses at 673 mm; ../shared/data/README.md)"};
    annotated_envelope.motion.start_attitudes = std::move(annotated);
    annotated_envelope.motion.attitude_spread_deg = 30;
    annotated_envelope.motion.min_depth = 600;
    annotated_envelope.motion.max_depth = 750;
    annotated_envelope.motion.max_angular_rate = 1.0;
    annotated_envelope.motion.max_speed = 60;  // mm/s
    envelopes.push_back(annotated_envelope);
    envelopes.push_back(AnyAttitude(annotated_envelope.motion, "600-750 mm, up to 1 rad/s"));
  } else if (name == "mustard") {
    OperatingEnvelope epose{
        .name = "epose-like",
        .description =
            "standing upright within 25 deg, any yaw, 0.38-0.55 m, turning at "
            "20-40 deg/s, up to 0.08 m/s",
        .source =
            "E-POSE's annotation scripts (github.com/oussamaabdulhay/E_Pose): each object "
            "stands fixed in the robot's base frame and the DAVIS346 moves with the arm "
            "(its pose on /dvs/pose); tilt, distance and rates are this project's reading "
            "of a table-top scene, not published figures"};
    epose.motion.upright_axis = Eigen::Vector3d::UnitZ();  // the google_16k mesh's long axis
    epose.motion.max_tilt_deg = 25;
    epose.motion.min_depth = 0.38;
    epose.motion.max_depth = 0.55;
    epose.motion.min_angular_rate = 20 * kDegree;
    epose.motion.max_angular_rate = 40 * kDegree;
    epose.motion.max_speed = 0.08;  // m/s
    envelopes.push_back(epose);
    RandomMotionOptions wide;
    wide.min_depth = 0.35;
    wide.max_depth = 0.6;
    wide.max_angular_rate = 2.0;
    wide.max_speed = 0.08;
    envelopes.push_back(AnyAttitude(wide, "0.35-0.6 m, up to 2 rad/s"));
  }
  return envelopes;
}

}  // namespace

nlohmann::json EnvelopeToJson(const OperatingEnvelope& envelope) {
  const RandomMotionOptions& m = envelope.motion;
  nlohmann::json json = {{"name", envelope.name},
                         {"description", envelope.description},
                         {"source", envelope.source},
                         {"depth", {m.min_depth, m.max_depth}},
                         {"angular_rate_rad_s", {m.min_angular_rate, m.max_angular_rate}},
                         {"max_speed", m.max_speed}};
  if (!m.start_attitudes.empty()) {
    json["attitudes"] = "annotated";
    json["spread_deg"] = m.attitude_spread_deg;
  } else if (m.upright_axis) {
    json["attitudes"] = "upright";
    json["upright_axis"] = {m.upright_axis->x(), m.upright_axis->y(), m.upright_axis->z()};
    json["max_tilt_deg"] = m.max_tilt_deg;
  } else {
    json["attitudes"] = "uniform";
  }
  return json;
}

std::vector<std::string> EnvelopeNames(const std::string& object) {
  std::vector<std::string> names;
  for (const OperatingEnvelope& envelope : EnvelopesOf(object, {})) names.push_back(envelope.name);
  return names;
}

absl::StatusOr<SimObject> LoadSimObject(const std::string& name, const std::string& dataset,
                                        const std::string& envelope) {
  SimObject object;
  object.name = name;
  std::vector<Eigen::Matrix3d> annotated;
  if (name == "builtin") {
    object.description = "the simulator's built-in scene (sim/default_scene.h)";
    Scene scene = DefaultScene();
    object.mesh = std::move(scene.mesh);
    object.landmarks = std::move(scene.landmarks);
    object.camera = scene.camera;
    object.symmetry = objects::SymmetryOf(name, object.mesh);
  } else if (name == "fresh" || name == "mustard") {
    ASSIGN_OR_RETURN(objects::ReferenceObject loaded, objects::LoadReferenceObject(name, dataset));
    object.description = std::move(loaded.description);
    object.dataset = std::move(loaded.dataset);
    object.mesh = std::move(loaded.mesh);
    object.landmarks = std::move(loaded.landmarks);
    object.camera = loaded.camera;
    object.symmetry = std::move(loaded.symmetry);
    annotated = std::move(loaded.annotated_attitudes);
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown object '", name, "' (", absl::StrJoin(objects::ObjectNames(), ", "), ")"));
  }
  std::vector<OperatingEnvelope> envelopes = EnvelopesOf(name, std::move(annotated));
  for (OperatingEnvelope& candidate : envelopes) {
    if (envelope.empty() || candidate.name == envelope) {
      object.envelope = std::move(candidate);
      object.motion = object.envelope.motion;
      return object;
    }
  }
  return absl::InvalidArgumentError(absl::StrCat("object ", name, " has no envelope '", envelope,
                                                 "' (", absl::StrJoin(EnvelopeNames(name), ", "),
                                                 ")"));
}

}  // namespace neuropose::sim
