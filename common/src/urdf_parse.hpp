#pragma once
// The core's one way into urdfdom (head_model.cpp, urdf_tree.cpp): parsing
// with urdfdom's own complaints captured into the ModelError's message.
#include "gaze/head_model.hpp"

#include <urdf_parser/urdf_parser.h>

#include <Eigen/Geometry>
#include <string>

namespace gaze::detail {

/// Parses URDF text; throws ModelError "<source>: invalid URDF: <urdfdom's words>".
urdf::ModelInterfaceSharedPtr parse_urdf(const std::string& xml, const std::string& source);

/// A URDF pose as an isometry (rotation normalised).
Eigen::Isometry3d to_isometry(const urdf::Pose& pose);

}  // namespace gaze::detail
