import math,sys
yaw=math.radians(float(sys.argv[2])); pit=math.radians(float(sys.argv[3]))
def mm(a,b): return [[sum(a[i][k]*b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]
cy,sy=math.cos(yaw),math.sin(yaw); cp,sp=math.cos(pit),math.sin(pit)
Ry=[[cy,0,sy,0],[0,1,0,0],[-sy,0,cy,0],[0,0,0,1]]
Rx=[[1,0,0,0],[0,cp,-sp,0],[0,sp,cp,0],[0,0,0,1]]
C=mm(Ry,Rx); Ci=[[C[j][i] if i<3 and j<3 else C[i][j] for j in range(4)] for i in range(4)]
Ci=[[C[j][i] for j in range(3)]+[0] for i in range(3)]+[[0,0,0,1]]
for l in open(sys.argv[1]):
    v=[float(x) for x in l.split()]; P=[v[0:4],v[4:8],v[8:12],[0,0,0,1]]
    Q=mm(mm(C,P),Ci)
    print(' '.join('%.9e'%Q[i][j] for i in range(3) for j in range(4)))
