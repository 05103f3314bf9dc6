version: 1
projector: {calibration: ../../content/demo/projector.yml}
camera: {width: 640, height: 480, fx: 700, fy: 700, cx: 320, cy: 240, look_at: {eye: [0.1, -0.4, 1], target: [0, 0, 0]}}
depth:
  drivr: openni2
