# Labelled calibration objects of `slipkit calibrate-rigidity` / `evaluate --task rigidity`:
# the paper's shapes on which its motor-load classifier works (cylinders and spheres), rigid
# and deformable, up to the stiffest deformable class to be told apart (600 kPa: hard
# rubber). youngs_modulus_kpa: 0 = rigid; deformable objects use the reduced model
# of slipkit.hand.deformable (squeeze stiffness in the report).
objects:
  - {name: can, shape: cylinder, diameter_mm: 50, length_mm: 100, mass_kg: 0.3}
  - {name: ball, shape: sphere, diameter_mm: 56, mass_kg: 0.25, grasp_depth_mm: 40}
  - {name: foam-can, shape: cylinder, diameter_mm: 50, length_mm: 100, mass_kg: 0.06, youngs_modulus_kpa: 40}
  - {name: foam-ball, shape: sphere, diameter_mm: 56, mass_kg: 0.05, grasp_depth_mm: 40, youngs_modulus_kpa: 40}
  - {name: rubber-can, shape: cylinder, diameter_mm: 50, length_mm: 100, mass_kg: 0.12, youngs_modulus_kpa: 200}
  - {name: rubber-ball, shape: sphere, diameter_mm: 56, mass_kg: 0.1, grasp_depth_mm: 40, youngs_modulus_kpa: 200}
  - {name: hard-rubber-can, shape: cylinder, diameter_mm: 50, length_mm: 100, mass_kg: 0.15, youngs_modulus_kpa: 600}
  - {name: hard-rubber-ball, shape: sphere, diameter_mm: 56, mass_kg: 0.12, grasp_depth_mm: 40, youngs_modulus_kpa: 600}
