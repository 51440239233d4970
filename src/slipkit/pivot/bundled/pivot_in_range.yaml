# Objects inside the demonstrations' training range (DemoConfig: mass 0.15-0.25 kg,
# length 180-220 mm, grasp offset 40-60 mm, friction 1.0-1.4, thickness 14-18 mm).
objects:
  - name: bar_200g
    mass_kg: 0.2
  - name: bar_light_short
    mass_kg: 0.16
    length_mm: 185
    grasp_offset_mm: 45
    friction: 1.3
  - name: bar_heavy_long
    mass_kg: 0.24
    length_mm: 215
    grasp_offset_mm: 58
    friction: 1.1
    thickness_mm: 15
