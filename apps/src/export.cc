// `movedepth export DIR`: the map and the trajectory of a reconstruction in other forms.
#include <fstream>
#include <cmath>
#include <nlohmann/json.hpp>
#include <ostream>

#include "movedepth/apps/commands.h"
#include "movedepth/apps/output_dir.h"
#include "movedepth/apps/output_layout.h"
#include "movedepth/core/file_util.h"
#include "movedepth/core/trajectory_io.h"
#include "movedepth/mapping/fusion.h"

namespace movedepth {

Status RunExport(const ExportOptions& o, std::ostream& out) {
  if (o.dir.empty()) return InvalidArgument("export needs an output folder of `movedepth reconstruct`");
  if (o.cloud.empty() && o.trajectory.empty()) return InvalidArgument("export: nothing to do (give --cloud and/or --trajectory)");
  if (!o.cloud.empty()) {
    const std::string ext = LowercaseExtension(o.cloud);
    if (ext != ".ply" && ext != ".pcd") return InvalidArgument("--cloud " + o.cloud + ": the extension must be .ply or .pcd");
    if (!(o.voxel_m >= 0) || !std::isfinite(o.voxel_m)) return InvalidArgument("--voxel must be a number >= 0 m");
    if (!o.crop.empty() && o.crop.size() != 6) {
      return InvalidArgument("--crop needs 6 numbers (xmin ymin zmin xmax ymax zmax), got " + std::to_string(o.crop.size()));
    }
    if (!o.crop.empty() && !(o.crop[0] <= o.crop[3] && o.crop[1] <= o.crop[4] && o.crop[2] <= o.crop[5])) {
      return InvalidArgument("--crop: each minimum must be <= its maximum");
    }
  }
  if (!o.trajectory.empty() && o.trajectory_format != "kitti" && o.trajectory_format != "tum") {
    return InvalidArgument("--trajectory-format: '" + o.trajectory_format + "' is not one of kitti, tum");
  }
  if (!o.cloud.empty()) {
    MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputFile(o.cloud, o.overwrite));
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<MapPoint> map, ReadPly(ReconstructLayout(o.dir).MapPly()));
    const size_t before = map.size();
    if (!o.crop.empty()) {
      map = CropMap(map, Eigen::Vector3f(o.crop[0], o.crop[1], o.crop[2]), Eigen::Vector3f(o.crop[3], o.crop[4], o.crop[5]));
      if (map.empty()) {
        return InvalidArgument("--crop keeps none of the " + std::to_string(before) +
                               " map points (world frame, metres: x right, y down, z forward of the first camera)");
      }
    }
    if (o.voxel_m > 0) {
      MOVEDEPTH_ASSIGN_OR_RETURN(map, DownsampleMap(map, o.voxel_m));
    }
    MOVEDEPTH_RETURN_IF_ERROR(LowercaseExtension(o.cloud) == ".ply" ? WritePly(o.cloud, map) : WritePcd(o.cloud, map));
    out << "map: " << before << " points -> " << map.size() << " points in " << o.cloud << "\n";
  }
  if (!o.trajectory.empty()) {
    MOVEDEPTH_RETURN_IF_ERROR(PrepareOutputFile(o.trajectory, o.overwrite));
    // The TUM file carries the timestamps; the KITTI one is the same poses without them.
    MOVEDEPTH_ASSIGN_OR_RETURN(std::vector<TimedPose> poses, ReadTumTrajectory(ReconstructLayout(o.dir).TrajectoryTum()));
    if (o.trajectory_format == "kitti") {
      std::vector<Pose3> p;
      for (const TimedPose& t : poses) p.push_back(t.world_from_cam);
      MOVEDEPTH_RETURN_IF_ERROR(WriteKittiTrajectory(o.trajectory, p));
    } else {
      MOVEDEPTH_RETURN_IF_ERROR(WriteTumTrajectory(o.trajectory, poses,
                                                   "exported by movedepth export from " + o.dir +
                                                       "\nworld_from_cam; seconds, metres; timestamp tx ty tz qx qy qz qw"));
    }
    out << "trajectory: " << poses.size() << " poses in " << o.trajectory << " (" << o.trajectory_format << ")\n";
  }
  return Status::Ok();
}

}  // namespace movedepth
