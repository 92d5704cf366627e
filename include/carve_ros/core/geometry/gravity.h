#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace carve::geometry {

// "Up" (against gravity) for a camera without an IMU, in the frame the poses are given in.
//
// From poses: cameras are held and mounted with little roll, so each optical x axis (right) is
// nearly horizontal; up is the direction most orthogonal to all of them (smallest eigenvector of
// sum x x^T). Unlike the mean optical -y, this is not tilted by a camera that looks down at a
// table (on 7-Scenes redkitchen: 5 degrees from the floor normal, the mean -y 24). When the x
// axes barely turn (a camera moving straight ahead), the mean -y made orthogonal to them.
Eigen::Vector3d estimateUpFromCameras(const std::vector<Eigen::Isometry3d>& T_W_C);

struct UpRefinement {
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  int supporting_normals = 0;  // normals that were averaged in the last pass (0: unchanged)
};

// Snaps `up` to the horizontal surfaces (floor, table tops) among `normals_W` (unit, any sign):
// the direction within 45 degrees of `up` that most normals lie within 5 degrees of, refined to
// their mean. Walls (90 degrees away) cannot win. Keeps the estimate when fewer than
// `min_support` normals agree, so a scene without horizontal surfaces cannot tip it.
UpRefinement refineUpWithNormals(const Eigen::Vector3d& up,
                                 const std::vector<Eigen::Vector3d>& normals_W,
                                 int min_support = 200);

// A gravity-aligned frame M at the camera's centre, REP 103 axes: z = up, x = the camera's
// viewing direction made horizontal, y = z cross x (left). Returns T_M_W.
Eigen::Isometry3d gravityAlignedFrame(const Eigen::Isometry3d& T_W_C, const Eigen::Vector3d& up_W);

}  // namespace carve::geometry
