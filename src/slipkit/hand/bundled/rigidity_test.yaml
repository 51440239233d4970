# Held-out objects of `slipkit evaluate --task rigidity`: other sizes and masses, other
# stiffnesses, and shapes not used for calibration: boxes and the toy brick (rigid,
# rectangular, sharp-edged: the paper's failure case). youngs_modulus_kpa: 0 = rigid.
objects:
  # rigid
  - {name: can-44, shape: cylinder, diameter_mm: 44, length_mm: 120, mass_kg: 0.25}
  - {name: can-60, shape: cylinder, diameter_mm: 60, length_mm: 90, mass_kg: 0.35}
  - {name: ball-50, shape: sphere, diameter_mm: 50, mass_kg: 0.2, grasp_depth_mm: 38}
  - {name: ball-62, shape: sphere, diameter_mm: 62, mass_kg: 0.3, grasp_depth_mm: 42}
  - {name: box, shape: box, width_mm: 40, length_mm: 80, height_mm: 64, mass_kg: 0.3, grasp_depth_mm: 32}
  - {name: box-56, shape: box, width_mm: 36, length_mm: 70, height_mm: 56, mass_kg: 0.25, grasp_depth_mm: 30}
  - {name: brick, shape: brick, width_mm: 32, length_mm: 64, height_mm: 44, stud_mm: 4, mass_kg: 0.25, grasp_depth_mm: 28}
  - {name: brick-52, shape: brick, width_mm: 32, length_mm: 96, height_mm: 52, stud_mm: 4, mass_kg: 0.3, grasp_depth_mm: 28}
  # deformable, stiffnesses not used for calibration
  - {name: sponge-can, shape: cylinder, diameter_mm: 56, length_mm: 100, mass_kg: 0.05, youngs_modulus_kpa: 25}
  - {name: soft-can, shape: cylinder, diameter_mm: 56, length_mm: 100, mass_kg: 0.09, youngs_modulus_kpa: 80}
  - {name: firm-can, shape: cylinder, diameter_mm: 56, length_mm: 100, mass_kg: 0.15, youngs_modulus_kpa: 250}
  - {name: sponge-ball, shape: sphere, diameter_mm: 60, mass_kg: 0.04, grasp_depth_mm: 40, youngs_modulus_kpa: 25}
  - {name: soft-ball, shape: sphere, diameter_mm: 60, mass_kg: 0.08, grasp_depth_mm: 40, youngs_modulus_kpa: 80}
  - {name: firm-ball, shape: sphere, diameter_mm: 60, mass_kg: 0.12, grasp_depth_mm: 40, youngs_modulus_kpa: 250}
  - {name: sponge-box, shape: box, width_mm: 40, length_mm: 80, height_mm: 60, mass_kg: 0.05, grasp_depth_mm: 32, youngs_modulus_kpa: 25}
  - {name: soft-box, shape: box, width_mm: 40, length_mm: 80, height_mm: 60, mass_kg: 0.09, grasp_depth_mm: 32, youngs_modulus_kpa: 80}
  - {name: firm-box, shape: box, width_mm: 40, length_mm: 80, height_mm: 60, mass_kg: 0.14, grasp_depth_mm: 32, youngs_modulus_kpa: 250}
