# movedepth_mapping: metric scale, pose graph, fusion, trajectory metrics. Ceres/PCL stay private.
add_library(movedepth_mapping
  src/alignment.cc
)
target_include_directories(movedepth_mapping PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(movedepth_mapping PUBLIC movedepth_core)
