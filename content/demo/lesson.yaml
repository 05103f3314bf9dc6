# The demo lesson: final assembly of the GB-20 gearbox on the simulated rig's bench.
# yaml-language-server: $schema=../../docs/lesson.schema.json
# Reference: docs/lessons.md. Check it with `sar author check content/demo/lesson.yaml --rig sim`,
# preview it with `sar author preview content/demo/lesson.yaml --rig sim --out out/preview`.
# Workbench frame: metres, z up, origin on the table; the operator stands at -y, so text reads
# along +x with its top towards +y. Sizes on the bench are in millimetres.
version: 1

meta:
  title: "GB-20 gearbox: final assembly"
  product: GB-20 gearbox
  author: SAR demo content
  revision: "1.0"
  language: en

layout:
  panels:
    - {name: counter, kind: counter, centre: [-0.33, 0.60], size_mm: [260, 34], text_mm: 16}
    - {name: instructions, kind: text, centre: [-0.33, 0.38], size_mm: [290, 250], text_mm: 13, title_mm: 18}
    - {name: picture, kind: image, centre: [0.34, 0.52], size_mm: [250, 150]}
    - {name: clip, kind: video, centre: [0.34, 0.31], size_mm: [250, 160]}
    - {name: status, kind: status, centre: [0.0, 0.66], size_mm: [420, 30], text_mm: 14}
  buttons:
    - {name: previous, action: previous, centre: [-0.11, 0.05], size_mm: [36, 36]}
    - {name: next, action: next, centre: [0.11, 0.05], size_mm: [36, 36]}
    - {name: play_pause, action: play_pause, centre: [0.185, 0.19], size_mm: [34, 34]}
    - {name: seek, action: seek, centre: [0.355, 0.19], size_mm: [240, 26]}
    - {name: redo_bolts, action: jump, label: "redo bolts", centre: [-0.33, 0.19], size_mm: [110, 36]}
  # The trays the parts come from (the simulated rig has them in the same places).
  bins:
    - {name: left, label: the left bin, centre: [-0.45, 0.0], size_mm: [140, 100], height_mm: 40}
    - {name: right, label: the right bin, centre: [0.45, 0.0], size_mm: [140, 100], height_mm: 40}

parts:
  # Where the fixture holds the housing (the simulated rig puts it here too).
  - name: housing
    mesh: gearbox_housing.glb
    workbench_from_part: {translation: [0.0, 0.20, 0.0], rotation_deg: [0, 0, 20]}
  # The fixture itself: a frame on the bench, never tracked. The placement guide of step 1 is
  # drawn relative to it, so it shows on the empty fixture, before the housing arrives.
  - name: fixture
    track: false
    workbench_from_part: {translation: [0.0, 0.20, 0.0], rotation_deg: [0, 0, 20]}
  # The parts put on the housing: each mesh is drawn where it sits on the housing, so its
  # assembled pose is the housing's frame. Their steps end when the depth sensor sees them there
  # (docs/verification.md); the ">" button stays as an override.
  - {name: bearing, mesh: parts/bearing.glb, assembled: {relative_to: housing}, bin: left}
  - {name: shaft, mesh: parts/shaft.glb, assembled: {relative_to: housing}, bin: left}
  - {name: cover, mesh: parts/cover.glb, assembled: {relative_to: housing}, bin: right}

steps:
  - id: housing
    title: 1. Place the housing
    text: |
      Put the housing into the fixture with the bearing boss towards the back right.

      Push it against both stops. The green outline shows where it belongs.
    images: [images/housing.png]
    video: {file: video/assembly.avi, in_s: 0.0, out_s: 2.0, loop: true}
    models:
      - {mesh: gearbox_housing.glb, relative_to: fixture, shading: outline, color: [0.1, 1.0, 0.2]}

  - id: bearing
    title: 2. Press in the bearing
    text: |
      Take one bearing 6001 from the bin on the left.

      Set it on the boss and press it in by hand until it sits flat. Do not hammer.
    images: [images/bearing.png]
    video: {file: video/assembly.avi, in_s: 2.0, out_s: 4.0}
    models:
      - {mesh: parts/bearing.glb, relative_to: housing, shading: outline, color: [1.0, 0.8, 0.1], blink_hz: 1.5}
    highlights:
      - {kind: arrow, relative_to: housing, from: [0.09, -0.06, 0.0], to: [0.035, -0.015, 0.0], color: [1.0, 0.8, 0.1]}
    confirm: {part: bearing, within_mm: 2, within_deg: 4}

  - id: shaft
    title: 3. Insert the shaft
    text: |
      Slide the shaft with its gear through the bearing, gear side up.

      Turn it by hand: it must spin freely.
    images: [images/shaft.png, images/bearing.png]
    video: {file: video/assembly.avi, in_s: 4.0, out_s: 6.0}
    models:
      - {mesh: parts/shaft.glb, relative_to: housing, shading: outline, color: [1.0, 0.8, 0.1]}
    confirm: {part: shaft, within_mm: 2, within_deg: 4}

  - id: cover
    title: 4. Fit the cover
    text: |
      Put the cover over the gear so that its four posts stand in the holes of the housing.
    images: [images/cover.png]
    video: {file: video/assembly.avi, in_s: 6.0, out_s: 8.0}
    models:
      - {mesh: parts/cover.glb, relative_to: housing, shading: outline, color: [1.0, 0.8, 0.1]}
    confirm: {part: cover, within_mm: 2, within_deg: 4}

  - id: bolts
    title: 5. Tighten the bolts
    text: |
      Four bolts M5 × 12, crosswise: front left, back right, front right, back left.

      Torque 4.5 N·m ± 0.3. Mark each bolt when done.
    images: [images/bolts.png]
    video: {file: video/assembly.avi, in_s: 8.0, out_s: 10.0}
    highlights:
      - {kind: box, relative_to: housing, pose: {translation: [0.02, 0.0, 0.117]}, size_mm: [86, 86, 10], color: [1.0, 0.8, 0.1], blink_hz: 1}

  - id: inspection
    title: 6. Inspect the gearbox
    text: |
      Compare the gearbox with the green outline. Every edge must match.

      If a bolt head stands out, press "redo bolts". Otherwise press ">" to finish.
    models:
      - {mesh: parts/gearbox_assembled.glb, relative_to: housing, shading: outline, color: [0.1, 1.0, 0.2]}
    buttons: [previous, next, redo_bolts]
    jumps: {redo_bolts: bolts}
