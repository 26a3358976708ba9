# libFuzzer targets, one per parser (MOVEDEPTH_FUZZ=ON with clang; scripts/fuzz.sh builds and runs
# them). The whole project is compiled with -fsanitize=fuzzer-no-link,address,undefined so the
# parsers are coverage-instrumented; each target links libFuzzer's main.
set(MOVEDEPTH_FUZZ_TARGETS
  checkpoint intrinsics kitti_calibration model_profile oxts pcd ply pth reconstruct_config speed_csv split
  synth_config timestamps train_config trajectory)
add_custom_target(fuzz_all)
foreach(name IN LISTS MOVEDEPTH_FUZZ_TARGETS)
  add_executable(${name}_fuzz ${name}_fuzz.cc)
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name}_fuzz PRIVATE movedepth_core)
  add_dependencies(fuzz_all ${name}_fuzz)
endforeach()
# Internal headers the targets reach into (the timestamp reader, the .pth and checkpoint readers).
target_include_directories(timestamps_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
target_link_libraries(speed_csv_fuzz PRIVATE movedepth_mapping)
target_link_libraries(ply_fuzz PRIVATE movedepth_mapping)
target_link_libraries(pcd_fuzz PRIVATE movedepth_mapping)
target_link_libraries(reconstruct_config_fuzz PRIVATE movedepth_commands)
target_link_libraries(synth_config_fuzz PRIVATE movedepth_viz)
foreach(name pth checkpoint train_config)
  target_include_directories(${name}_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/core/net)
  target_link_libraries(${name}_fuzz PRIVATE movedepth_net ${TORCH_LIBRARIES})
endforeach()
