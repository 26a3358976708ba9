include(GoogleTest)
set(MOVEDEPTH_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Real KITTI data for the real-data tests (they skip where it is absent)")

add_library(movedepth_test_support INTERFACE)
target_compile_definitions(movedepth_test_support INTERFACE
  MOVEDEPTH_SHARED_DATA_DIR="${MOVEDEPTH_SHARED_DATA}"
  MOVEDEPTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  MOVEDEPTH_BINARY="$<TARGET_FILE:movedepth>")
target_include_directories(movedepth_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(movedepth_test_support INTERFACE GTest::gtest GTest::gtest_main)

set(MOVEDEPTH_TEST_ENV "")
if(MOVEDEPTH_SANITIZE)
  set(MOVEDEPTH_TEST_ENV "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp")
endif()

function(movedepth_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE movedepth_test_support)
  add_dependencies(${name} movedepth)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "${MOVEDEPTH_TEST_ENV}")
endfunction()

movedepth_test(core_tests
  core/camera_test.cc
  core/config_test.cc
  core/depth_calibration_test.cc
  core/depth_metrics_test.cc
  core/file_util_test.cc
  core/kitti_test.cc
  core/kitti_real_test.cc
  core/sources_test.cc
  core/trajectory_io_test.cc
  core/yaml_fields_test.cc
)
target_link_libraries(core_tests PRIVATE movedepth_core opencv_imgcodecs opencv_imgproc opencv_videoio)

movedepth_test(mapping_tests
  mapping/alignment_test.cc
  mapping/bundle_adjustment_test.cc
  mapping/consistency_test.cc
  mapping/cloud_readers_test.cc
  mapping/flow_depth_test.cc
  mapping/fusion_test.cc
  mapping/geometric_refinement_test.cc
  mapping/lidar_registration_test.cc
  mapping/map_io_test.cc
  mapping/map_metrics_test.cc
  mapping/odometry_test.cc
  mapping/pose_graph_test.cc
  mapping/scale_test.cc
  mapping/trajectory_metrics_test.cc
)
# PCL here only to check that files cross both ways between PCL and our readers/writers.
find_package(PCL REQUIRED COMPONENTS common io)
target_include_directories(mapping_tests SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_include_directories(mapping_tests PRIVATE ${PROJECT_SOURCE_DIR})  # internal headers (mapping/src)
target_compile_definitions(mapping_tests PRIVATE ${PCL_DEFINITIONS})
if(MOVEDEPTH_SANITIZE)
  target_compile_definitions(mapping_tests PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)  # as in mapping/
endif()
target_link_libraries(mapping_tests PRIVATE movedepth_mapping opencv_imgproc ${PCL_LIBRARIES})

movedepth_test(viz_tests viz/colormap_test.cc viz/renderer_test.cc viz/synth_test.cc)
target_link_libraries(viz_tests PRIVATE movedepth_viz opencv_imgproc opencv_imgcodecs)

movedepth_test(app_tests apps/cli_test.cc apps/reconstruct_config_test.cc)
target_link_libraries(app_tests PRIVATE movedepth_commands movedepth_mapping opencv_imgcodecs opencv_videoio)

if(MOVEDEPTH_WITH_TORCH)
  movedepth_test(net_tests net/torch_runtime_test.cc net/parity_test.cc net/estimator_test.cc net/train_test.cc net/eval_test.cc net/fast_conv_test.cc net/one_forward_test.cc net/adapt_test.cc net/losses_test.cc net/ddp_test.cc
                 net/disparity_tail_test.cc)
  pkg_check_modules(MINIZIP_TESTS REQUIRED IMPORTED_TARGET minizip)  # where a checkpoint's entries lie
  target_link_libraries(net_tests PRIVATE movedepth_net movedepth_viz ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc
                        PkgConfig::MINIZIP_TESTS)
  target_include_directories(net_tests PRIVATE ${PROJECT_SOURCE_DIR}/core/net)
endif()

if(MOVEDEPTH_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(synth_bench bench/synth_bench.cc)
  target_link_libraries(synth_bench PRIVATE movedepth_viz benchmark::benchmark)
  add_executable(mapping_bench bench/mapping_bench.cc)
  target_link_libraries(mapping_bench PRIVATE movedepth_mapping movedepth_test_support benchmark::benchmark opencv_imgcodecs)
  if(MOVEDEPTH_WITH_TORCH)
    add_executable(net_bench bench/net_bench.cc)
    target_link_libraries(net_bench PRIVATE movedepth_net movedepth_test_support benchmark::benchmark opencv_imgproc ${TORCH_LIBRARIES})
    target_include_directories(net_bench PRIVATE ${PROJECT_SOURCE_DIR}/core/net)
  endif()
endif()
