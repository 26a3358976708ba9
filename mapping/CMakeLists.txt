# movedepth_mapping: metric scale, Ceres pose graph, PCL fusion and export, trajectory metrics.
# Ceres and PCL stay private: the public headers speak Eigen, OpenCV and std types.
find_package(Ceres REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d video)
find_package(PCL REQUIRED COMPONENTS common io filters kdtree search sample_consensus registration)

add_library(movedepth_mapping
  src/alignment.cc
  src/bundle_adjustment.cc
  src/cloud_readers.cc
  src/consistency.cc
  src/flow_depth.cc
  src/fusion.cc
  src/geometric_refinement.cc
  src/lidar_registration.cc
  src/map_io.cc
  src/map_metrics.cc
  src/odometry.cc
  src/pose_graph.cc
  src/scale.cc
  src/trajectory_metrics.cc
)
target_include_directories(movedepth_mapping PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(movedepth_mapping SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(movedepth_mapping PRIVATE ${PCL_DEFINITIONS})
if(MOVEDEPTH_SANITIZE)
  # Under ASan, Eigen switches to its own aligned malloc, while the (unsanitized) PCL and Ceres
  # libraries allocate with plain malloc: Eigen objects crossing that boundary would be freed by
  # the wrong allocator. glibc/ASan malloc are 16-byte aligned, so keep Eigen on plain malloc.
  target_compile_definitions(movedepth_mapping PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
target_link_libraries(movedepth_mapping PUBLIC movedepth_core opencv_core
                                        PRIVATE Ceres::ceres ${PCL_LIBRARIES} opencv_imgproc opencv_calib3d opencv_video)
# PCL's GICP templates (Umeyama on Eigen 3-vectors) trip gcc 12's -Warray-bounds, a known false
# positive on Eigen's unaligned SSE loads; only this file instantiates them.
set_source_files_properties(src/lidar_registration.cc PROPERTIES COMPILE_OPTIONS -Wno-array-bounds)
