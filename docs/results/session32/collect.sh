#!/bin/bash
# copies the small outputs of every session-32 run into docs/results/session32/
R=/work/main/docs/results/session32; mkdir -p $R/runs
cd /tmp/s32
for d in */; do d=${d%/}
  [ -f $d/summary.json ] || continue; mkdir -p $R/runs/$d
  for f in summary.json frames.csv depth_metric.json depth_median.json eval_map.json traj.txt trajectory_kitti.txt config_effective.yaml; do [ -f $d/$f ] && cp $d/$f $R/runs/$d/; done
  [ -f $d/adapt/log.csv ] && cp $d/adapt/log.csv $R/runs/$d/adapt_log.csv
  [ -f $d.log ] && cp $d.log $R/runs/$d/console.log
done
cp batch*.sh batch*.out runs.sh collect.sh $R/
du -sh $R
