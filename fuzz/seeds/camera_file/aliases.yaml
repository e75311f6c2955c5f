a: &a [1, 2, 3]
b: &b [*a, *a, *a]
c: &c [*b, *b, *b]
image_width: 640
image_height: 480
camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}
