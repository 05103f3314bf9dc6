# A scene with a misspelt key, for apps/sar_render_bad_scene.
version: 1
objects:
  - name: housing
    mesh: ../../content/demo/gearbox_housing.glb
    shadng: outline
