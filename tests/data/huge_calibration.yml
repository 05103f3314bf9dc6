%YAML:1.0
---
version: 1
devices:
   - projector
projector:
   image_width: 2000000000
   image_height: 800
   camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 1520., 0., 6.4129999999999995e+02, 0., 1512.,
          7.8620000000000005e+02, 0., 0., 1. ]
   distortion_coefficients: !!opencv-matrix
      rows: 1
      cols: 5
      dt: d
      data: [ -2.9999999999999999e-02, 1.2000000000000000e-02,
          4.0000000000000002e-04, -2.9999999999999997e-04, 0. ]
   workbench_from_device: !!opencv-matrix
      rows: 4
      cols: 4
      dt: d
      data: [ 1., 0., 0., 0., 0., -9.2467809847471605e-01,
          3.8074980525429492e-01, -4.1999999999999998e-01, 0.,
          -3.8074980525429492e-01, -9.2467809847471605e-01,
          1.0200000000000000e+00, 0., 0., 0., 1. ]
