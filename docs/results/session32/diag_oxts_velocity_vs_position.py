# Diagnostic (session 32): integrates the OXTS velocities (vn, ve) of KITTI 0013 and compares the path with the
# OXTS GPS positions (Mercator, in the first frame heading: forward, left). Run: python3 THIS_FILE
import math,glob
D='/work/shared/data/kitti_raw/2011_09_26/2011_09_26_drive_0013_sync/oxts'
fs=sorted(glob.glob(D+'/data/*.txt'))
rows=[list(map(float,open(f).read().split())) for f in fs]
ts=[]
for l in open(D+'/timestamps.txt'):
  h,m,s=l.split()[1].split(':'); ts.append(int(h)*3600+int(m)*60+float(s))
er=6378137.0; scale=math.cos(math.radians(rows[0][0]))
def merc(r):
  x=scale*er*math.radians(r[1]); y=scale*er*math.log(math.tan(math.pi/4+math.radians(r[0])/2)); return x,y
x0,y0=merc(rows[0])
# integrate ve (east), vn (north)
ix,iy=0.0,0.0
yaw0=rows[0][5]
def rot(dx,dy):  # into frame-0 heading: forward, left
  c,s=math.cos(yaw0),math.sin(yaw0); return dx*c+dy*s, -dx*s+dy*c
for i,r in enumerate(rows):
  if i>0:
    dt=ts[i]-ts[i-1]; p=rows[i-1]
    ix+=0.5*(p[7]+r[7])*dt; iy+=0.5*(p[6]+r[6])*dt
  px,py=merc(r); f,l=rot(px-x0,py-y0); fi,li=rot(ix,iy)
  if i%6==0: print(i,'pos fwd %.2f left %.2f | vel-integrated fwd %.2f left %.2f | diff left %.2f | slip(vl/vf) %.2f deg yaw %.2f'%(f,l,fi,li,l-li,math.degrees(math.atan2(r[9],r[8])),math.degrees(r[5]-yaw0)))
