# A lap joint (paper Figure 2, type L): one plate over another; the seam is the step.
name: lap-steel
description: Lap joint, upper plate over the lower, fillet along the step, mild steel
workpiece:
  pose: [880.0, 80.0, -250.0, 0.0, 0.0, 5.0]
  joint: lap
  material: steel
  length_mm: 340
  width_mm: 260
  thickness_mm: 8          # lower plate
  upper_thickness_mm: 5    # upper plate, from the crevice to the far edge
  gap_mm: 1.5              # the dark crevice at the foot of the step
  brightness_delta: 0.06
  seam:
    shape: line
    angle_deg: 0           # along the plates' edge (the workpiece pose turns it in the image)
view:
  distance_mm: 660
  tilt_deg: 20             # from the open side, looking at the step's face
  roll_deg: 5
lighting:
  key_direction_base: [-0.35, -0.3, 0.88]   # sun from the open side: the step's face is lit
