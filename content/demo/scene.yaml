# The demo scene: a gearbox housing on the bench, as the projector lights it. The part is filled
# very dark blue and its outline (silhouette and sharp edges) is bright green: the inspection
# look of the seed system. Poses are workbench_from_object: metres, degrees; z up, origin on the
# table. Reference: docs/scene.md.
version: 1
background: [0, 0, 0]
objects:
  - name: housing_fill
    mesh: gearbox_housing.glb
    workbench_from_object:
      translation: [0.0, 0.20, 0.0]
      rotation_deg: [0, 0, 20]
    shading: unlit
    color: [0.02, 0.04, 0.25]
    vertex_colors: false
  - name: housing_outline
    mesh: gearbox_housing.glb
    workbench_from_object:
      translation: [0.0, 0.20, 0.0]
      rotation_deg: [0, 0, 20]
    shading: outline
    color: [0.1, 1.0, 0.2]
  - name: work_area
    mesh: work_area_frame.glb
    workbench_from_object:
      translation: [0.0, 0.20, 0.0]
    shading: unlit
    color: [0.9, 0.9, 0.9]
