S3=/tmp/s27/synth_2003/synth_sync; S2=/tmp/s27/synth_2002/synth_sync; GT=/tmp/s28/gt/gt_trajectory_kitti.txt
./runs.sh s2003_on $S3 $S3/poses.txt --set scale.source=camera_height
./runs.sh s2003_off $S3 $S3/poses.txt --set scale.source=camera_height --set geometry.step_from_depth=false
./runs.sh s2002_on $S2 $S2/poses.txt --set scale.source=camera_height
./runs.sh s2002_off $S2 $S2/poses.txt --set scale.source=camera_height --set geometry.step_from_depth=false
./runs.sh dna_on /tmp/dash/drive13.mp4 $GT --calib /tmp/dash/intrinsics.yaml
./runs.sh dna_off /tmp/dash/drive13.mp4 $GT --calib /tmp/dash/intrinsics.yaml --set geometry.step_from_depth=false
