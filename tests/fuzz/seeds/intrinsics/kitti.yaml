# pinhole intrinsics
fx: 721.5377
fy: 721.5377
cx: 609.5593
cy: 172.854
width: 1242
height: 375
fps: 10
