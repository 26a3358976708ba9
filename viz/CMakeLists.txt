# movedepth_viz: everything that makes pixels: colour maps, the OSMesa renderer, the synthetic
# driving world. OpenGL/OSMesa stay private.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)

add_library(movedepth_viz
  src/colormap.cc
  src/map_video.cc
  src/osmesa_renderer.cc
  src/video.cc
  src/synth_config.cc
  src/synthetic_world.cc
  src/textures.cc
)
target_include_directories(movedepth_viz PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(movedepth_viz PUBLIC movedepth_core opencv_core
                                    PRIVATE opencv_imgproc opencv_imgcodecs opencv_videoio PkgConfig::OSMESA nlohmann_json::nlohmann_json)
