# Broken on purpose: engine/lesson/src/lesson_test.cc checks the problem below is reported.
# expect: line=15 key=parts[0].tracking message=a map of tracker options
version: 1
meta: {title: Test lesson, language: en}
layout:
  panels:
    - {name: text, kind: text, centre: [-0.3, 0.35], size_mm: [260, 200], text_mm: 13}
    - {name: picture, kind: image, centre: [0.3, 0.45], size_mm: [200, 120]}
    - {name: clip, kind: video, centre: [0.3, 0.25], size_mm: [200, 120]}
  buttons:
    - {name: previous, action: previous, centre: [-0.1, 0.05], size_mm: [30, 30]}
    - {name: next, action: next, centre: [0.1, 0.05], size_mm: [30, 30]}
    - {name: restart, action: jump, centre: [0.0, 0.12], size_mm: [60, 30]}
parts:
  - {name: base, mesh: assets/part.glb, workbench_from_part: {translation: [0, 0.2, 0]}, tracking: 0.5}
steps:
  - id: one
    title: First
    text: Hello.
    images: [assets/pic.png]
    video: {file: assets/clip.avi}
  - id: two
    title: Second
    models:
      - {mesh: assets/part.glb, relative_to: base}
    jumps: {restart: one}
