# Objects outside the training range: different mass, length, grasp offset and friction
# (the paper's future work: "the model needs to be evaluated with different objects").
objects:
  - name: heavy_300g
    mass_kg: 0.3
  - name: light_100g
    mass_kg: 0.1
  - name: long_260mm
    length_mm: 260
    grasp_offset_mm: 80
  - name: slippery
    friction: 0.8
  - name: rod_cylinder
    shape: cylinder
    thickness_mm: 14
