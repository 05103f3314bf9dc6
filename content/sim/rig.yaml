# The simulated workbench: the embedded default rig (`--rig sim`). Reference: docs/rig.md.
# Workbench frame: metres, z up, origin on the table; device poses use OpenCV axes.
version: 1
seed: 1
# What the runtime believes about the devices: the calibration of this twin, made on first use
# by the same procedure as `sar calibrate capture/run/depth` and cached (docs/rig.md, "Truth and
# belief"). The device values below are the twin's design; its true devices differ by `twin`.
calibration: auto

twin:
  mounting: {translation_m: 0.005, rotation_deg: 0.5, focal_fraction: 0.01, principal_px: 4}

projector:
  driver: sim
  calibration: ../demo/projector.yml   # intrinsics, distortion and pose
  brightness: 1.0     # irradiance of a white pixel at 1 m (ambient is in the same units)
  gamma: 2.2
  black_level: 0.002  # a black pixel's light, fraction of white (contrast 500:1)
  focus_m: 1.18       # focused on the middle of the bench (1.10-1.27 m along its axis)
  aperture_m: 0.008   # a 16 mm f/2 lens: a blur circle of 1.5 px 15 cm above the bench

camera:               # a colour camera rigidly mounted beside the projector
  driver: sim
  width: 1280
  height: 1024
  fx: 1400.0
  fy: 1400.0
  cx: 639.5
  cy: 511.5
  distortion: [-0.05, 0.02, 0.0, 0.0, 0.0]
  look_at: {eye: [0.15, -0.40, 1.00], target: [0.0, 0.18, 0.0], up: [0, 1, 0]}
  exposure: 2.0
  gain: 1.0
  gamma: 2.2
  shot_noise: 0.01
  read_noise: 0.003
  blur_px: 0.6
  vignetting: 0.3     # 30 % less light in the image corners

depth:                # a Kinect v1 / Xtion class sensor
  driver: sim
  width: 640
  height: 480
  fx: 580.0
  fy: 580.0
  cx: 319.5
  cy: 239.5
  # Behind the bench's far edge, looking back towards the operator: a finger pressing a button
  # points towards it. Mounted over the operator's side, it looks down the finger of a press
  # tilted 15-30 degrees towards the operator and cannot see the fingertip (docs/teaching.md).
  look_at: {eye: [0.05, 0.75, 1.0], target: [0.0, 0.10, 0.0], up: [0, -1, 0]}
  range_m: [0.4, 4.0]
  fps: 30
  baseline_m: 0.075
  # The realistic twin: axial noise after Nguyen et al. 2012, quantised disparity, correlated
  # noise, a fixed warp, mixed pixels, the emitter's shadow, dark and specular surfaces (docs/rig.md,
  # "Depth sensor profiles"; a noise key written here overrides the profile's). basic: the simpler
  # twin of before issue #10; tof: a Kinect v2 / Azure Kinect class sensor; ideal: for debugging.
  profile: structured_light

scene:
  ambient: 0.15
  # 1.2 m wide, 0.8 m deep; its front edge (the operator's side) at y = -0.1
  bench: {size_m: [1.2, 0.8], centre_m: [0.0, 0.3], albedo: [0.55, 0.55, 0.52]}
  chessboard:
    inner_corners: [9, 6]
    square_m: 0.03
    border_squares: 1
    workbench_from_board: {translation: [-0.42, 0.12, 0.0], rotation_deg: [0, 0, 0]}
  # Trays at the operator's left and right (content/demo/lesson.yaml's layout.bins says the same).
  bins:
    - {name: left, workbench_from_bin: {translation: [-0.45, 0.0, 0.0]}, size_mm: [140, 100, 40]}
    - {name: right, workbench_from_bin: {translation: [0.45, 0.0, 0.0]}, size_mm: [140, 100, 40]}
  parts:
    - name: housing
      mesh: ../demo/gearbox_housing.glb
      albedo: [0.62, 0.64, 0.68]
      # where content/demo/scene.yaml expects it, so the projected outline lands on it
      workbench_from_object: {translation: [0.0, 0.20, 0.0], rotation_deg: [0, 0, 20]}
    # The parts the demo lesson puts on it, in their bins (drawn where they sit on the housing:
    # the twin stands each on its bin's floor, at the offset given; docs/rig.md).
    - {name: bearing, mesh: ../demo/parts/bearing.glb, albedo: [0.72, 0.73, 0.76], in_bin: left,
       workbench_from_object: {translation: [-0.035, 0.0, 0.0]}}
    - {name: shaft, mesh: ../demo/parts/shaft.glb, albedo: [0.70, 0.62, 0.40], in_bin: left,
       workbench_from_object: {translation: [0.03, 0.0, 0.0]}}
    - {name: cover, mesh: ../demo/parts/cover.glb, albedo: [0.30, 0.30, 0.32], in_bin: right}
  hand:
    finger_radius_m: 0.009
    finger_length_m: 0.09
    finger_tilt_deg: 45   # from vertical, towards the operator (-y)
    keyframes:
      - {t_s: 0.0, fingertip: [0.30, -0.10, 0.25]}
      - {t_s: 1.0, fingertip: [0.10, 0.05, 0.06]}
      - {t_s: 2.0, fingertip: [0.10, 0.05, 0.01]}
      - {t_s: 3.0, fingertip: [0.30, -0.10, 0.25]}
