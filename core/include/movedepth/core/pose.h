// Rigid transforms. Poses are named by what they map: `b_from_a` takes a point expressed in frame a
// to frame b, x_in_b = b_from_a * x_in_a. Translations are in metres unless a name says otherwise
// (network outputs are in network units until scaled).
//
// Quaternion order: Eigen's Quaterniond stores (x, y, z, w); TUM files use "qx qy qz qw".
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>

namespace movedepth {

using Pose3 = Eigen::Isometry3d;

// KITTI pose lines hold the top 3x4 block of b_from_a, row-major.
Pose3 PoseFromKitti12(const std::array<double, 12>& row_major_3x4);
std::array<double, 12> PoseToKitti12(const Pose3& b_from_a);

// Pose from a translation and a quaternion (normalised here).
Pose3 PoseFromTranslationQuaternion(const Eigen::Vector3d& t, const Eigen::Quaterniond& q);

// Projects the rotation block onto SO(3) (nearest rotation, via SVD); keeps the translation.
// Calibration files and text poses carry rounding that makes R slightly non-orthonormal.
Pose3 Orthonormalized(const Eigen::Matrix4d& m);

// Rotation angle of a pose, radians, in [0, pi].
double RotationAngleRad(const Pose3& pose);

}  // namespace movedepth
