import math, statistics as st, sys
def load(p):
    out=[]
    for l in open(p):
        v=[float(x) for x in l.split()]
        out.append(([v[0:3],v[4:7],v[8:11]],[v[3],v[7],v[11]]))
    return out
def rel(a,b):
    Ra,ta=a; Rb,tb=b; d=[tb[i]-ta[i] for i in range(3)]
    return [sum(Ra[k][j]*d[k] for k in range(3)) for j in range(3)]
e=load(sys.argv[1]); g=load(sys.argv[2])  # movedepth groundtruth --input DRIVE --out GT: GT/gt_trajectory_kitti.txt
lat=[];ver=[]
for i in range(1,len(e)):
    te=rel(e[i-1],e[i]); tg=rel(g[i-1],g[i])
    lat.append(math.degrees(math.atan2(te[0],te[2])-math.atan2(tg[0],tg[2])))
    ver.append(math.degrees(math.atan2(-te[1],te[2])-math.atan2(-tg[1],tg[2])))
print('lateral median %.3f mean %.3f | vertical median %.3f mean %.3f | end x err %.2f m'%(st.median(lat),st.mean(lat),st.median(ver),st.mean(ver), e[-1][1][0]-g[-1][1][0]))
