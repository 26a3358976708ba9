# movedepth_viz: everything that makes pixels (colour maps; the OSMesa renderer and synthetic world).
add_library(movedepth_viz
  src/colormap.cc
)
target_include_directories(movedepth_viz PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(movedepth_viz PUBLIC movedepth_core opencv_core PRIVATE opencv_imgproc)
