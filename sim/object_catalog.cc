#include "sim/object_catalog.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "base/status_macros.h"
#include "objects/object_catalog.h"
#include "sim/default_scene.h"

namespace neuropose::sim {

absl::StatusOr<SimObject> LoadSimObject(const std::string& name, const std::string& dataset) {
  SimObject object;
  object.name = name;
  if (name == "builtin") {
    object.description = "the simulator's built-in scene (sim/default_scene.h)";
    Scene scene = DefaultScene();
    object.mesh = std::move(scene.mesh);
    object.landmarks = std::move(scene.landmarks);
    object.camera = scene.camera;
    return object;
  }
  if (name != "fresh" && name != "mustard") {
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown object '", name, "' (", absl::StrJoin(objects::ObjectNames(), ", "), ")"));
  }
  ASSIGN_OR_RETURN(objects::ReferenceObject loaded, objects::LoadReferenceObject(name, dataset));
  object.description = std::move(loaded.description);
  object.dataset = std::move(loaded.dataset);
  object.mesh = std::move(loaded.mesh);
  object.landmarks = std::move(loaded.landmarks);
  object.camera = loaded.camera;
  if (name == "fresh") {
    object.motion.start_attitudes = std::move(loaded.annotated_attitudes);
    object.motion.min_depth = 600;
    object.motion.max_depth = 750;
    object.motion.max_angular_rate = 1.0;
    object.motion.max_speed = 60;  // mm/s
    object.motion.attitude_spread_deg = 30;
  } else {
    object.motion.min_depth = 0.35;
    object.motion.max_depth = 0.6;
    object.motion.max_angular_rate = 2.0;
    object.motion.max_speed = 0.08;  // m/s
  }
  return object;
}

}  // namespace neuropose::sim
