import numpy as np, cv2, glob, os, sys
dump,net,gtdir=sys.argv[1:4]; mov=sys.argv[4] if len(sys.argv)>4 else None
rows=[]
for c in sorted(glob.glob(dump+'/*.csv')):
    f=int(os.path.basename(c)[:-4])
    if f%3: continue
    gt=cv2.imread(f'{gtdir}/{f:010d}.png',cv2.IMREAD_UNCHANGED).astype(np.float32)/256
    nd=cv2.imread(f'{net}/depth/{f:06d}.png',cv2.IMREAD_UNCHANGED).astype(np.float32)/256
    mm=cv2.imread(f'{mov}/{f:010d}.png',cv2.IMREAD_UNCHANGED) if mov else None
    P=np.loadtxt(c,delimiter=',',ndmin=2)
    for t,u,v,d,w in P:
        u=int(round(u)); v=int(round(v)); z=gt[v,u]
        if z<1 or z>80: continue
        rows.append((t,d,z,nd[v,u],w,v, (mm[v,u]>0) if mm is not None else 0))
R=np.array(rows)
for t in [0,1]:
    r=R[R[:,0]==t]; e=np.abs(r[:,1]/r[:,2]-1); en=np.abs(r[:,3]/r[:,2]-1)
    print(('tracks','flow')[t],f'n {len(r)} median {np.median(e):.4f} mean {e.mean():.4f} ratio {np.median(r[:,1]/r[:,2]):.4f} | net median {np.median(en):.4f} mean {en.mean():.4f} ratio {np.median(r[:,3]/r[:,2]):.4f} | moving share {r[:,6].mean():.3f}')
    if t==1:
        for lo,hi in [(0,10),(10,20),(20,40),(40,80)]:
            m=(r[:,2]>=lo)&(r[:,2]<hi); print(f'   gt[{lo},{hi}) n {m.sum()} flow mean {e[m].mean():.4f} net mean {en[m].mean():.4f}')
        m=r[:,6]>0; print(f'   moving n {m.sum()} flow mean {e[m].mean() if m.sum() else 0:.4f} net {en[m].mean() if m.sum() else 0:.4f}')
r=R[(R[:,0]==1)&(R[:,2]<10)]; e=r[:,1]/r[:,2]
print('near: rows hist', np.histogram(r[:,5],bins=[0,150,200,250,300,350,376])[0])
print('near ratio percentiles', np.percentile(e,[5,25,50,75,95]).round(3))
bad=r[np.abs(e-1)>0.2]; print('bad n',len(bad),'rows', np.histogram(bad[:,5],bins=[0,150,200,250,300,350,376])[0], 'ratio med', np.median(bad[:,1]/bad[:,2]), 'gt med', np.median(bad[:,2]), 'w med', np.median(bad[:,4]))
