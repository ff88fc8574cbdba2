# CornerPoint3D in place of CenterPoint, paper scale (a base fragment for
# configs/paper/cornerpoint3d_*.yaml): what the paper changes, nothing else.
model:
  name: cornerpoint3d
  head: {type: corner_heatmap}    # nearest-corner heatmap + corner-to-centre head
  msgm: {kernel_sizes: [1, 3, 5]} # the multi-scale gated module before the head
