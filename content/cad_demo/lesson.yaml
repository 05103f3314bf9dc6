# The CAD demo lesson: a planar ferrite core (an EPL 22/6/16 E core closed by an I 22/2.5/16
# plate), drafted with `sar author new` from FreeCAD's STEP assembly of it (Debian's
# freecad-common: /usr/share/freecad/Mod/Idf/Idflibs/I22_2_5_16withEPL22_6_16.stp), then edited:
# the parts renamed (e_core, i_core, with their files), the title and the texts written. The
# poses, meshes, outlines, pictures, bins and the highlight are the draft's. docs/cad.md.
# Run it: sar teach content/cad_demo/lesson.yaml --rig sim
version: 1

meta:
  title: "EPL 22/6/16 ferrite core: closing the core"
  product: EPL 22/6/16 core set
  author: "drafted from I22_2_5_16withEPL22_6_16.stp, edited"
  revision: "1.0"
  language: en

layout:
  panels:
    - {name: counter, kind: counter, centre: [-0.33, 0.60], size_mm: [260, 34], text_mm: 16}
    - {name: instructions, kind: text, centre: [-0.33, 0.38], size_mm: [290, 250], text_mm: 13, title_mm: 18}
    - {name: picture, kind: image, centre: [0.34, 0.45], size_mm: [260, 195]}
    - {name: status, kind: status, centre: [0.0, 0.66], size_mm: [420, 30], text_mm: 14}
  buttons:
    - {name: previous, action: previous, centre: [-0.11, 0.05], size_mm: [36, 36]}
    - {name: next, action: next, centre: [0.11, 0.05], size_mm: [36, 36]}
  bins:
    - {name: left, label: the left bin, centre: [-0.45, 0.0], size_mm: [140, 100], height_mm: 40}
    - {name: right, label: the right bin, centre: [0.45, 0.0], size_mm: [140, 100], height_mm: 40}

parts:
  # The base part, where the fixture holds it; the fixture itself, a frame never tracked.
  - name: e_core
    mesh: parts/e_core.glb
    # Too small for the depth sensor to find: what is drawn on it stays where the fixture holds it.
    track: false
    workbench_from_part: {translation: [-0.007405, 0.205712, 0.004104], quaternion_wxyz: [0.6963642, 0.6963642, 0.1227878, 0.1227878]}
  - name: fixture
    track: false
    workbench_from_part: {translation: [-0.007405, 0.205712, 0.004104], quaternion_wxyz: [0.6963642, 0.6963642, 0.1227878, 0.1227878]}
  # The parts, where the assembly has them on the base part.
  - name: i_core  # Open CASCADE STEP translator 6.3 2/2 (the file names its parts no better)
    mesh: parts/i_core.glb
    assembled: {relative_to: e_core, pose: {translation: [0.000000, 0.000000, 0.000000]}}
    bin: left

steps:
  - id: e_core
    title: "1. Place the E core"
    text: |
      Put the E core into the fixture with its legs up, the long side along the stops.

      The green outline shows where it belongs. Keep the pole faces clean: no fingerprints.
    images: [images/step_01_e_core.png]
    models:
      - {mesh: parts/e_core.glb, relative_to: fixture, shading: outline, color: [0.1, 1.0, 0.2]}

  - id: i_core
    title: "2. Close the core with the I plate"
    text: |
      Take an I plate from the left bin and lay it flat on the three legs, edges flush with the E core.

      Press it down lightly: no gap may show. Then press ">".
    images: [images/step_02_i_core.png]
    models:
      - {mesh: parts/i_core.glb, relative_to: e_core, pose: {translation: [0.000000, 0.000000, 0.000000]}, shading: outline, color: [1.0, 0.8, 0.1], blink_hz: 1.5}
    highlights:
      - {kind: box, relative_to: e_core, pose: {translation: [0.005004, 0.002946, 0.007900]}, size_mm: [31.8, 12.5, 25.8], color: [1.0, 0.8, 0.1]}
    # Too small or thin for the depth sensor to see it in place: the step ends on ">".

  - id: inspection
    title: "3. Inspect the core"
    text: |
      Compare the closed core with the green outline. Every edge must match.

      Press ">" to finish.
    models:
      - {mesh: outlines/e_core.glb, relative_to: e_core, pose: {translation: [0.000000, 0.000000, 0.000000]}, shading: unlit}
      - {mesh: outlines/i_core.glb, relative_to: e_core, pose: {translation: [0.000000, 0.000000, 0.000000]}, shading: unlit}
