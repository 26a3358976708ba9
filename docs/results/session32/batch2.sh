S3=/tmp/s27/synth_2003/synth_sync; S2=/tmp/s27/synth_2002/synth_sync; GT=/tmp/s28/gt/gt_trajectory_kitti.txt; SA=/work/main/data_samples/sample_drive/synth_sync
K=/work/shared/data/kitti_raw/2011_09_26/2011_09_26_drive_0013_sync
./runs.sh dad_on /tmp/dash/drive13.mp4 $GT --calib /tmp/dash/intrinsics.yaml --adapt
./runs.sh dad_off /tmp/dash/drive13.mp4 $GT --calib /tmp/dash/intrinsics.yaml --adapt --set geometry.step_from_depth=false
./runs.sh k_on $K $GT --adapt
./runs.sh sample_on2 $SA $SA/poses.txt --set scale.source=camera_height
./runs.sh s2003_on2 $S3 $S3/poses.txt --set scale.source=camera_height
./runs.sh s2002_on2 $S2 $S2/poses.txt --set scale.source=camera_height
./runs.sh s2003ad_on $S3 $S3/poses.txt --adapt --set scale.source=camera_height
./runs.sh s2003ad_off $S3 $S3/poses.txt --adapt --set scale.source=camera_height --set geometry.step_from_depth=false
