import math
def M(v): return [[v[0],v[1],v[2],v[3]],[v[4],v[5],v[6],v[7]],[v[8],v[9],v[10],v[11]],[0,0,0,1]]
def mul(A,B): return [[sum(A[i][k]*B[k][j] for k in range(4)) for j in range(4)] for i in range(4)]
def inv(A):
  R=[[A[j][i] for j in range(3)] for i in range(3)]; t=[-sum(R[i][k]*A[k][3] for k in range(3)) for i in range(3)]
  return [R[0]+[t[0]],R[1]+[t[1]],R[2]+[t[2]],[0,0,0,1]]
def load(f): return [M(list(map(float,l.split()))) for l in open(f) if l.strip()]
C='/work/shared/data/kitti_raw/2011_09_26/'
def kv(f):
  d={}
  for l in open(f):
    if ':' in l:
      k,v=l.split(':',1)
      try: d[k]=list(map(float,v.split()))
      except: pass
  return d
vc=kv(C+'calib_velo_to_cam.txt'); cc=kv(C+'calib_cam_to_cam.txt')
V=[vc['R'][0:3]+[vc['T'][0]],vc['R'][3:6]+[vc['T'][1]],vc['R'][6:9]+[vc['T'][2]],[0,0,0,1]]
r=cc['R_rect_00']; Rr=[r[0:3]+[0],r[3:6]+[0],r[6:9]+[0],[0,0,0,1]]
P=cc['P_rect_02']; B=[[1,0,0,P[3]/P[0]],[0,1,0,P[7]/P[5]],[0,0,1,P[11]],[0,0,0,1]]
Cm=mul(B,mul(Rr,V))  # rect2_from_velo
import sys
est=load(sys.argv[1]); gt=load('/tmp/s28/gt/gt_trajectory_kitti.txt')
def d(T):
  t=[T[0][3],T[1][3],T[2][3]]; n=math.sqrt(sum(x*x for x in t))
  return math.degrees(math.atan2(t[0],t[2])), math.degrees(math.atan2(-t[1],t[2])), n, math.degrees(math.atan2(T[0][2],T[2][2]))
print('pair  fit | icp yaw pitch len rotyaw | gt | est')
sums={'icp-gt':[0,0],'est-icp':[0,0],'est-gt':[0,0]};n=0
for l in open('/tmp/icp/pairs.txt'):
  v=l.split(); i,j=int(v[0]),int(v[1]); T=M(list(map(float,v[2:14]))); fit=float(v[14])
  Ti=mul(Cm,mul(T,inv(Cm)))  # rect_i_from_rect_j
  Tg=mul(inv(gt[i]),gt[j]); Te=mul(inv(est[i]),est[j])
  a,b,c=d(Ti),d(Tg),d(Te)
  print('%3d %3d %5.2f | %6.2f %6.2f %6.2f %6.2f | %6.2f %6.2f %6.2f %6.2f | %6.2f %6.2f %6.2f %6.2f'%((i,j,fit)+a+b+c))
  if fit<3:
    n+=1
    for k,(x,y) in {'icp-gt':(a,b),'est-icp':(c,a),'est-gt':(c,b)}.items(): sums[k][0]+=x[0]-y[0]; sums[k][1]+=x[1]-y[1]
for k,v in sums.items(): print(k,'mean dir yaw diff %.2f pitch diff %.2f over %d pairs'%(v[0]/n,v[1]/n,n))
# chain
links={}
for l in open('/tmp/icp/pairs.txt'):
  v=l.split(); links[(int(v[0]),int(v[1]))]=mul(Cm,mul(M(list(map(float,v[2:14]))),inv(Cm)))
chain=[0,5,10,20,30,35,40,45,50,60,65,70,80,85,90,95,100,105,110,115,120,125,130,135,140]
W=[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]; lo={0:W}
for a,b in zip(chain,chain[1:]): W=mul(W,links[(a,b)]); lo[b]=W
def pos(T): return [T[0][3],T[1][3],T[2][3]]
def dist(a,b): return math.sqrt(sum((x-y)**2 for x,y in zip(a,b)))
import statistics
print('frame | est-lidarodo | gt-lidarodo | est-gt')
de,dg,deg=[],[],[]
for f in chain:
  a=dist(pos(est[f]),pos(lo[f])); b=dist(pos(gt[f]),pos(lo[f])); c=dist(pos(est[f]),pos(gt[f])); de.append(a);dg.append(b);deg.append(c)
  print(f,'%.3f %.3f %.3f'%(a,b,c), [round(x,2) for x in pos(lo[f])])
rm=lambda v: math.sqrt(sum(x*x for x in v)/len(v))
print('rmse est-lidarodo %.3f gt-lidarodo %.3f est-gt %.3f'%(rm(de),rm(dg),rm(deg)))
