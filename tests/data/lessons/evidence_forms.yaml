# The evidence forms of docs/verification.md, for the schema test (tests/CMakeLists.txt: lesson/schema_evidence).
version: 1
meta: {title: Verified, language: en}
layout:
  panels:
    - {name: text, kind: text, centre: [-0.3, 0.35], size_mm: [260, 200], text_mm: 13}
  buttons:
    - {name: next, action: next, centre: [0.1, 0.05], size_mm: [30, 30]}
  bins:
    - {name: caps, label: the left bin, centre: [-0.4, 0.05], size_mm: [140, 100], height_mm: 35}
parts:
  - {name: base, mesh: assets/part.glb, workbench_from_part: {translation: [0, 0.2, 0], rotation_deg: [0, 0, 90]}}
  - {name: cap, mesh: assets/part.glb, assembled: {relative_to: base, pose: {translation: [0.01, 0, 0.05]}}, bin: caps}
steps:
  - {id: one, title: Cap on, confirm: {part: cap, within_mm: 1.5, settle_s: 0.5}}
  - {id: two, title: Pick, confirm: {all: [{pick: caps}, {part: cap, at: {relative_to: base, pose: {rotation_deg: [0, 0, 90]}}, within_deg: 5}]}}
  - {id: three, title: Take it off, confirm: {any: [{absent: cap}, {part: cap, at: assembled}]}}
  - {id: four, title: Button, confirm: {button: next}}
