S3=/tmp/s27/synth_2003/synth_sync; S2=/tmp/s27/synth_2002/synth_sync; GT=/tmp/s28/gt/gt_trajectory_kitti.txt; SA=/work/main/data_samples/sample_drive/synth_sync
for d in 15 50; do
./runs.sh sample_d$d $SA $SA/poses.txt --set scale.source=camera_height --set geometry.step_max_depth_m=$d
./runs.sh s2003_d$d $S3 $S3/poses.txt --set scale.source=camera_height --set geometry.step_max_depth_m=$d
./runs.sh s2002_d$d $S2 $S2/poses.txt --set scale.source=camera_height --set geometry.step_max_depth_m=$d
done
