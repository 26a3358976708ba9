import numpy as np, cv2, sys, glob, os
dump=sys.argv[1]; net=sys.argv[2] if len(sys.argv)>2 else None
rows=[]
for g in sorted(glob.glob('/tmp/s27/gtz/depth/*.png')):
    f=int(os.path.basename(g)[:-4]); gt=cv2.imread(g,cv2.IMREAD_UNCHANGED).astype(np.float32)/256
    P=np.loadtxt(f'{dump}/{f}.csv',delimiter=',')
    if net: nd=cv2.imread(f'{net}/depth/{f:06d}.png',cv2.IMREAD_UNCHANGED).astype(np.float32)/256
    H,W=gt.shape
    for t,u,v,d,w in P:
        u=int(round(u)); v=int(round(v))
        if u<1 or v<1 or u>=W-1 or v>=H-1: continue
        patch=gt[v-1:v+2,u-1:u+2]; vals=patch[patch>0]
        if len(vals)==0: continue
        z=np.median(vals)
        if z<1 or z>80: continue
        rows.append((f,t,u,v,d,w,z, nd[v,u] if net else 0))
R=np.array(rows)
def rep(mask,name):
    r=R[mask]
    if len(r)==0: print(name,'none'); return
    e=np.abs(r[:,4]/r[:,6]-1); ratio=np.median(r[:,4]/r[:,6])
    s=f'{name}: n {len(r)} median|e| {np.median(e):.4f} mean {e.mean():.4f} median ratio {ratio:.4f}'
    if net: en=np.abs(r[:,7]/r[:,6]-1); s+=f'  net at same px: median {np.median(en):.4f} mean {en.mean():.4f} ratio {np.median(r[:,7]/r[:,6]):.4f}'
    print(s)
rep(R[:,1]==0,'tracks'); rep(R[:,1]==1,'flow')
for lo,hi in [(1,1.5),(1.5,2.5),(2.5,3.99),(3.99,5)]: rep((R[:,1]==1)&(R[:,5]>=lo)&(R[:,5]<hi),f'flow w[{lo},{hi})')
for lo,hi in [(0,10),(10,20),(20,40),(40,80)]: rep((R[:,1]==1)&(R[:,6]>=lo)&(R[:,6]<hi),f'flow gt[{lo},{hi})')
for lo,hi in [(0,200),(200,260),(260,320),(320,376)]: rep((R[:,1]==1)&(R[:,3]>=lo)&(R[:,3]<hi),f'flow row[{lo},{hi})')
