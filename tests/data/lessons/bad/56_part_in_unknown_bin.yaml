# Broken on purpose: engine/lesson/src/lesson_test.cc checks the problem below is reported.
# expect: line=15 key=parts[1].bin message=no bin named 'right'
version: 1
meta: {title: Test lesson, language: en}
layout:
  panels:
    - {name: text, kind: text, centre: [-0.3, 0.35], size_mm: [260, 200], text_mm: 13}
  buttons:
    - {name: previous, action: previous, centre: [-0.1, 0.05], size_mm: [30, 30]}
    - {name: next, action: next, centre: [0.1, 0.05], size_mm: [30, 30]}
  bins:
    - {name: left, label: the left bin, centre: [-0.4, 0.05], size_mm: [140, 100]}
parts:
  - {name: base, mesh: assets/part.glb, workbench_from_part: {translation: [0, 0.2, 0]}}
  - {name: cap, mesh: assets/part.glb, assembled: {relative_to: base}, bin: right}
steps:
  - id: one
    title: First
    text: Hello.
    confirm: {part: cap}
