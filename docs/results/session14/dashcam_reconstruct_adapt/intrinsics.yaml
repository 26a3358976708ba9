# pinhole intrinsics of KITTI 0013 camera 2 (P_rect_02), the MP4's 1242x374 frames
fx: 721.5377
fy: 721.5377
cx: 609.5593
cy: 172.854
width: 1242
height: 374
fps: 10
