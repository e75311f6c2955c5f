image_width: 1280
image_height: 1024
camera_name: touchdown-sim
camera_matrix:
  rows: 3
  cols: 3
  data: [536.9484701643879, 0.0, 639.5, 0.0, 536.9484701643879, 511.5, 0.0, 0.0, 1.0]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [-0.02, 0.003, -0.0004, 2e-5]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [536.9484701643879, 0.0, 639.5, 0.0, 0.0, 536.9484701643879, 511.5, 0.0, 0.0, 0.0, 1.0, 0.0]
