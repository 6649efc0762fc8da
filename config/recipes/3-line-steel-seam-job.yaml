# Recipe 3: the line-steel part welded by the robot's own job along the measured seam
# (handoff: write), with the torch pose of the seam frame at every point.
# swpd writes P010 = SWP, P011 = approach point, P012 = EWP, then the seam's points SWP first,
# every seam.spacing_mm, into P020, P021, ... (at most seam_max_points: P020-P099 here), their
# number into I011, and last B010 = 1 (2: no EWP, 3: refused, nothing usable written).
# A job for it (the controller must have P020-P099):
#   SET B010 0 ... (PLC: GUIDE 3) ... WAIT B010<>0   JUMP *REFUSED IF B010=3
#   MOVL P011 V=150.0  MOVL P010 V=15.0  ARCON  then P[020 + k] for k = 1 .. I011-1  ARCOF
number: 3
name: line steel seam job
joint: butt
capture_pose: current
nominal_swp: [900.0, 150.0, -250.0]
tolerance_mm: 10.0
standoff_mm: 40.0
orient_torch: true               # the seam frame's torch pose (null/absent: seam.orient_torch)
work_angle_deg: 0.0              # about the travel direction (seam.work_angle_deg when absent)
travel_angle_deg: 10.0           # push angle (seam.travel_angle_deg when absent)
handoff:
  mode: write
  variables:
    swp_p: 10
    approach_p: 11
    ewp_p: 12
    result_kind: B
    result_index: 10
    seam_first_p: 20             # the seam's first point (the SWP); null: the seam is not written
    seam_max_points: 80          # a seam giving more points is refused (ERR DOUBT, B010 = 3)
    seam_count_i: 11             # receives the number of points written
