# movedepth_core: torch-free types, frame sources, file formats and configs.
add_library(movedepth_core
  src/adapt_options.cc
  src/allocator.cc
  src/camera.cc
  src/console.cc
  src/cpu_info.cc
  src/config.cc
  src/depth_calibration.cc
  src/depth_metrics.cc
  src/file_util.cc
  src/frame_source.cc
  src/kitti.cc
  src/model_profile.cc
  src/option_table.cc
  src/parallel.cc
  src/pose.cc
  src/progress.cc
  src/sources.cc
  src/status.cc
  src/synth_layout.cc
  src/text_util.cc
  src/thread_wait.cc
  src/trajectory_io.cc
  src/warp.cc
  src/yaml_fields.cc
)
target_include_directories(movedepth_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                          PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(movedepth_core
  PUBLIC Eigen3::Eigen opencv_core
  PUBLIC yaml-cpp
  PRIVATE opencv_imgproc opencv_imgcodecs opencv_videoio opencv_ximgproc)

# movedepth_net: the LibTorch part of core (network, training and its config, evaluation), with
# its public headers in include/movedepth/net/ (torch-free: torch stays private).
if(MOVEDEPTH_WITH_TORCH)
  add_library(movedepth_net
    net/checkpoint.cc
    net/depth_estimator.cc
    net/distributed.cc
    net/evaluation.cc
    net/losses.cc
    net/photometric_fused.cc
    net/train_config.cc
    net/trainer.cc
    net/training_data.cc
    net/adaptation.cc
    net/movedepth_model.cc
    net/networks.cc
    net/pth_reader.cc
    net/torch_runtime.cc
  )
  target_include_directories(movedepth_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                           PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/net)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(MINIZIP REQUIRED IMPORTED_TARGET minizip)  # checkpoint CRC verification
  target_link_libraries(movedepth_net PUBLIC movedepth_core PRIVATE ${TORCH_LIBRARIES} opencv_imgproc nlohmann_json::nlohmann_json
                        PkgConfig::MINIZIP)
  target_compile_definitions(movedepth_net PUBLIC MOVEDEPTH_HAVE_TORCH=1)
  # Data-parallel training: c10d's ProcessGroupGloo header needs Gloo's (libgloo-dev) and
  # USE_C10D_GLOO; without them `train --world-size > 1` says so.
  find_path(GLOO_INCLUDE_DIR gloo/config.h)
  find_library(GLOO_LIBRARY gloo)
  if(GLOO_INCLUDE_DIR AND GLOO_LIBRARY)
    target_compile_definitions(movedepth_net PRIVATE USE_C10D_GLOO)
    target_link_libraries(movedepth_net PRIVATE ${GLOO_LIBRARY})
  else()
    message(WARNING "libgloo-dev not found: distributed training (train --world-size > 1) disabled")
  endif()
endif()
