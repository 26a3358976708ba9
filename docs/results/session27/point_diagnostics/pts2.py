import numpy as np, cv2, glob, os, sys
dump=sys.argv[1]; net=sys.argv[2]
res={}
for g in sorted(glob.glob('/tmp/s27/gtz/depth/*.png')):
    f=int(os.path.basename(g)[:-4]); gt=cv2.imread(g,cv2.IMREAD_UNCHANGED).astype(np.float32)/256
    nd=cv2.imread(f'{net}/depth/{f:06d}.png',cv2.IMREAD_UNCHANGED).astype(np.float32)/256
    P=np.loadtxt(f'{dump}/{f}.csv',delimiter=','); P=P[P[:,0]==1]
    H,W=gt.shape; by={}
    for t,u,v,d,w in P: by.setdefault((int(u),int(v)),[]).append(d)
    for (u,v),ds in by.items():
        if u<1 or v<1 or u>=W-1 or v>=H-1: continue
        patch=gt[v-1:v+2,u-1:u+2]; vals=patch[patch>0]
        if len(vals)==0: continue
        z=np.median(vals)
        if z<1 or z>80: continue
        n=nd[v,u]
        if len(ds)==1: res.setdefault('single',[]).append((ds[0],z,n))
        else:
            a=abs(np.log(ds[0]/ds[1])); m=np.sqrt(ds[0]*ds[1])
            key='pair agree<%.2f'%(0.03 if a<0.03 else 0.1 if a<0.1 else 9)
            res.setdefault(key,[]).append((m,z,n))
for k,v in sorted(res.items()):
    r=np.array(v); e=np.abs(r[:,0]/r[:,1]-1); en=np.abs(r[:,2]/r[:,1]-1)
    print(f'{k}: n {len(r)} flow median {np.median(e):.4f} mean {e.mean():.4f} p90 {np.percentile(e,90):.3f}; net median {np.median(en):.4f} mean {en.mean():.4f}')
    # gate by agreement with the net
    lr=np.abs(np.log(r[:,0]/r[:,2]))
    for gth in [0.1,0.2,0.3]:
        m=lr<gth; print(f'    |log flow/net|<{gth}: n {m.sum()} flow mean {e[m].mean():.4f} net mean {en[m].mean():.4f}')
