#!/bin/bash
# usage: runs.sh NAME INPUT GT_POSES [reconstruct args...]   (no adaptation unless --adapt given)
set -u
N=$1; IN=$2; GT=$3; shift 3
cd /tmp/s32; export GOMP_SPINCOUNT=3000
S=$(date +%s)
${MD:-/tmp/md32} reconstruct --input $IN --model /work/main/data_samples/model_lite.ckpt --out $N --no-progress --threads 2 --overwrite "$@" > $N.log 2>&1
echo "rc=$? job_s=$(( $(date +%s) - S ))" >> $N.log
D=/work/shared/data/kitti_raw/2011_09_26/2011_09_26_drive_0013_sync
EIN=$IN; [[ $IN == *.mp4 ]] && EIN=$D
/tmp/md32 eval-depth $N --input $EIN --out $N/depth_metric.json > /dev/null 2>&1
/tmp/md32 eval-depth $N --input $EIN --median-scaling --out $N/depth_median.json > /dev/null 2>&1
/tmp/md32 eval-map $N --input $EIN --threads 2 --out $N/eval_map.json > /dev/null 2>&1
/tmp/md32 eval-traj --est $N/trajectory_kitti.txt --gt $GT > $N/traj.txt 2>&1
python3 - $N <<'PY'
import json,sys,re
n=sys.argv[1]
m=json.load(open(n+'/depth_metric.json')); md=json.load(open(n+'/depth_median.json'))
try:
  em=json.load(open(n+'/eval_map.json')); cov=em.get('lidar_covered_no_alignment') or em.get('no_alignment'); mp='%.3f'%cov['median_m']
  al=em.get('lidar_covered_se3_aligned') or em.get('se3_aligned'); mp+='/%.3f'%al['median_m']
except Exception as e: mp='?'
t=open(n+'/traj.txt').read()
dist=re.search(r'ground truth ([\d.]+) m, estimate ([\d.]+) m',t); ate=re.search(r'ATE none\s+rmse\s+([\d.]+)',t); te=re.search(r't_err ([\d.]+) %, r_err ([\d.]+)',t)
job=re.search(r'job_s=(\d+)',open(n+'.log').read())
print('%-22s depth %.4f/%.4f d1 %.3f | map %s | path %s/%s ATE %s t_err %s r_err %s | job %s s'%(n,m['abs_rel'],md['abs_rel'],m['a1'],mp,dist.group(2) if dist else '?',dist.group(1) if dist else '?',ate.group(1) if ate else '?',te.group(1) if te else '-',te.group(2) if te else '-',job.group(1) if job else '?'))
PY
