// A PnP problem as the wire's Correspondences message (the inverse direction, with the
// service's checks, is server/proto_convert.h).
#pragma once

#include "geometry/types.h"
#include "neuropose/v1/pose_service.pb.h"

namespace neuropose {

v1::Correspondences CorrespondencesFromProblem(const geometry::PnPProblem& problem);

}  // namespace neuropose
