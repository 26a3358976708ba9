# movedepth_commands: the subcommand bodies (tests call them); movedepth: the thin CLI.
add_library(movedepth_commands
  src/adapt.cc
  src/bench.cc
  src/eval_depth.cc
  src/eval_map.cc
  src/eval_traj.cc
  src/groundtruth.cc
  src/net_commands.cc
  src/export.cc
  src/info.cc
  src/output_dir.cc
  src/output_layout.cc
  src/reconstruct.cc
  src/reconstruct_config.cc
  src/reconstruct_stages.cc
  src/render.cc
  src/synth.cc
)
target_include_directories(movedepth_commands PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(movedepth_commands
  PUBLIC movedepth_core movedepth_mapping movedepth_viz
  PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog opencv_imgproc)

if(MOVEDEPTH_WITH_TORCH)
  target_link_libraries(movedepth_commands PUBLIC movedepth_net)
endif()

add_executable(movedepth main.cc)
target_link_libraries(movedepth PRIVATE movedepth_commands CLI11::CLI11)

