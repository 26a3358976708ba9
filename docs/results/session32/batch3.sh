S3=/tmp/s27/synth_2003/synth_sync; S2=/tmp/s27/synth_2002/synth_sync; GT=/tmp/s28/gt/gt_trajectory_kitti.txt; SA=/work/main/data_samples/sample_drive/synth_sync
./runs.sh sample_t $SA $SA/poses.txt --set scale.source=camera_height
./runs.sh s2003_t $S3 $S3/poses.txt --set scale.source=camera_height
./runs.sh s2002_t $S2 $S2/poses.txt --set scale.source=camera_height
./runs.sh dna_t /tmp/dash/drive13.mp4 $GT --calib /tmp/dash/intrinsics.yaml
./runs.sh dad_t /tmp/dash/drive13.mp4 $GT --calib /tmp/dash/intrinsics.yaml --adapt
./runs.sh s2003ad_t $S3 $S3/poses.txt --adapt --set scale.source=camera_height
./runs.sh s2003ad_off $S3 $S3/poses.txt --adapt --set scale.source=camera_height --set geometry.step_from_depth=false
./runs.sh s2002ad_t $S2 $S2/poses.txt --adapt --set scale.source=camera_height
./runs.sh s2002ad_off $S2 $S2/poses.txt --adapt --set scale.source=camera_height --set geometry.step_from_depth=false
