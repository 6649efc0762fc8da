# swpd configuration — the embedded default: fake controller and virtual stereo rig on
# this machine. Every key is shown with its default; relative paths resolve against the
# folder of this file. An unknown key, a wrong type or an out-of-range value stops swpd
# with one line naming this file and the key.

controller:
  # Primary link to the robot controller: hses (High-Speed Ethernet Server, UDP),
  # eserver (Ethernet Server function, TCP), serial (RS-232C data transmission) or
  # fake (the simulated robot model called in-process, no wire; for tests).
  transport: hses
  host: 127.0.0.1          # the one controller address swpd ever talks to
  hses_port: 10040         # UDP; HSES robot-control port
  eserver_port: 80         # TCP; Ethernet Server function
  serial:
    device: /dev/ttyS0     # or a pyserial URL (e.g. a pseudo-terminal path)
    baudrate: 9600
    parity: E              # N, E or O
    stopbits: 1            # 1 or 2
    # Link timers and retries; set them equal to the controller's parameters RS034-RS037
    # (these are the manual's initial values). A dead cable is declared after about
    # timer_a_s x (retry_enq + 1) per try.
    timer_a_s: 3.0         # sequence monitoring (ENQ/ACK, block/ACK)
    timer_b_s: 20.0        # text reception monitoring
    retry_enq: 10          # resendings of a control character (Retry 1)
    retry_nak: 3           # resendings of a text after NAK (Retry 2)
  timeout_s: 0.5           # one request's reply timeout
  retries: 3               # re-sends of a read (moves are never re-sent blindly)
  fallback: [eserver, serial]   # tried in order when the primary link fails
  failover_after: 3        # consecutive failed requests that make a link "down"
  probe_primary_s: 5.0     # how often a down primary is probed to switch back
  # A move whose reply was lost is never re-sent: the robot is held and RESET is refused
  # for this long after it was sent, the longest a late copy is assumed to stay in the
  # network (protocols/motion-faults.md).
  move_window_s: 10.0
  # HSES: wait this long (s) on the socket itself for a reply before going through the
  # event loop (blocks the loop that long); 0 = off.
  hses_fast_wait_s: 0.0

robot:
  # The robot's reachable TCP box, robot base frame, mm (its soft limits; these defaults are
  # the fake robot's). motion.envelope must lie inside it.
  limits:
    min: [-2000.0, -2000.0, -1000.0]
    max: [2000.0, 2000.0, 2500.0]

cameras:
  # device: a V4L2 path (/dev/video0), an index ("0") or "virtual" (rendered from the
  # fake robot's current pose; needs sim.enabled or controller.transport: fake).
  left:
    device: virtual
    width: 768
    height: 576
    fps: 25.0
    fourcc: YUYV
    exposure: -1.0         # -1 = camera's automatic exposure
  right:
    device: virtual
    width: 768
    height: 576
    fps: 25.0
    fourcc: YUYV
    exposure: -1.0
  # Frames thrown away before each pair: V4L2 drivers queue a few buffers, so a few grabs
  # make sure the pair was exposed after the robot stopped.
  flush_frames: 3
  # Longest wait for one open or stereo pair of the V4L2 cameras: a driver hanging in a grab
  # fails the job (ERR CAMERA) instead of blocking it for ever.
  timeout_s: 10.0

calibration:
  path: calibration.example.yaml   # OpenCV FileStorage YAML (docs/calibration-format.md)
  board:                   # the calibration chessboard (docs/calibration.md)
    cols: 9                # inner corners along a row (one odd and one even count)
    rows: 6
    square_mm: 30.0        # measured on the print
  auto:                    # swpd calibrate auto / CALIBRATE: poses planned around the board
    speed_mm_s: 100.0      # reduced speed of every calibration move (<= motion.max_speed_mm_s)
    poses: 20              # poses planned (views that turn out poor are dropped)
    max_tilt_deg: 30.0     # largest tilt of the line of sight away from the start view
    distance_spread: 0.15  # distances vary by +-this fraction of the start distance
    clearance_mm: 150.0    # the TCP keeps at least this far from the board's plane
    min_views: 10          # refuse with fewer good views
  check:                   # swpd calibrate check / CHECK
    limit_mm: 0.5          # corners found vs predicted, mean 3D distance at the board
    poses: 3               # stored calibration poses the check captures from
    due_at_startup: false  # DETECT/GUIDE refuse (ERR CALIB) until a CHECK passes after start
    due_every_jobs: 0      # ... and again after this many DETECT/GUIDE jobs (0 = never)

vision:
  canny_low: 30.0          # Canny hysteresis thresholds (gradient magnitude)
  canny_high: 90.0
  window_width: 31         # fine-step window M x N around the initial SWP, px
  window_height: 31
  d_min: 3.0               # triangle-angle corner detector (paper eq. 3)
  d_max: 5.0
  alpha_max_deg: 150.0
  poly_degree: 3           # least-squares polynomial degree (paper eq. 1)
  max_gap_px: 4.0          # an edge break larger than this near the SWP -> SUSAN on grey
  joint: auto              # auto, butt, v-groove, lap or tee (paper Figure 2): what is welded.
                           # lap / tee: located only when named here (the crevice beside the
                           # step's face; refused if the images show no lap / tee); auto refuses them.
                           # butt / v-groove: plate ends staggered at the SWP by up to 8 px are accepted
                           # v-groove: the seam in 3D is measured on the top plates' plane (else refused)
  max_seam_width_px: 9.0   # a dark band wider than this is not a seam line
  min_confidence: 0.5      # below this an image's SWP is reported as not found
  swp_end: larger-x        # larger-x: the SWP is the seam end with the bigger image x (paper);
                           # in-view: the same, but when that end runs out of the image, the
                           # one end in view (welding towards the frame's edge)

stereo:
  max_ray_gap_mm: 1.5      # common-perpendicular length above which no 3D point is made
  max_epipolar_px: 2.0     # epipolar distance above which no 3D point is made
  # Every result's 3D uncertainty: pixel_sigma_px (one image's SWP, per coordinate, 1 sigma)
  # propagated through the rig's geometry at the point's range; `unc` in the replies is the
  # 1-sigma along the worst direction (nearly the depth). Above max_uncertainty_mm the
  # result is refused (ERR DOUBT). A point whose depth (left camera z) is outside
  # working_range_mm, the distances the rig was calibrated for, is refused (ERR RANGE);
  # a calibration file with its own working_range_mm (swpd calibrate stereo) narrows it.
  pixel_sigma_px: 0.1
  max_uncertainty_mm: 1.0
  working_range_mm: [450.0, 950.0]

seam:                      # the seam in 3D (SEAM, swpd detect --seam) and the torch pose at the SWP
  spacing_mm: 5.0          # the seam points are resampled this far apart along the seam
  min_crossing_deg: 8.0    # a seam point whose epipolar line crosses the seam at a smaller angle is
                           # poorly determined: placed on the measured plate surface and marked
  max_points: 100          # at most this many points (SEAM refuses a longer seam: raise spacing_mm)
  work_angle_deg: 0.0      # torch tilt about the travel direction from the surface normal (a lap or
                           # tee: from the bisector of its two faces)
  travel_angle_deg: 10.0   # torch tilt about the lateral axis; > 0 a push angle (tip ahead)
  orient_torch: false      # GUIDE ends in this torch pose (approach along its axis) instead of
                           # keeping the capture orientation (DETECT and the handoff give it too);
                           # a recipe's orient_torch / work_angle_deg / travel_angle_deg override
  max_reorient_deg: 45.0   # GUIDE refuses (ENVELOPE) a torch pose turned more than this from capture

motion:
  approach_standoff_mm: 40.0   # approach point = SWP + standoff along the approach direction
  fast_speed_mm_s: 150.0       # move to the approach point
  slow_speed_mm_s: 15.0        # final move onto the SWP
  max_speed_mm_s: 250.0        # no commanded speed may exceed this
  arrival_tolerance_mm: 0.1    # position read-back must agree this well
  ewp_tolerance_mm: 1.0        # WATCH: "at the end position" within this distance
  leave_distance_mm: 80.0      # LEAVE: retract this far along the approach direction
  min_confidence: 0.6          # never move on a detection less confident than this
  move_timeout_s: 60.0
  watch_timeout_s: 600.0       # WATCH without an argument gives up after this long
  # GUIDE only: when the SWP is not found or is doubtful (occlusion by the torch or wire,
  # a reflection), capture again from up to recapture_attempts other poses: sideways
  # shifts by recapture_shift_mm along the left image's +x, -x, +y, -y (against occluders
  # fixed to the cameras), orbits by recapture_orbit_deg about the point where the optical
  # axes cross (against reflections), then shifts by twice the distance along +x, -x. Two
  # results from different poses must then agree within recapture_confirm_mm before the
  # torch moves; the robot returns to the first capture pose before the approach.
  # 0 attempts = refuse at once.
  recapture_attempts: 10
  recapture_shift_mm: 60.0
  recapture_orbit_deg: 20.0
  recapture_confirm_mm: 0.8
  envelope:                    # allowed TCP targets, robot base frame, mm (inside robot.limits)
    min: [-1500.0, -1500.0, -500.0]
    max: [1500.0, 1500.0, 1500.0]

plc:
  host: 127.0.0.1
  port: 5020
  allow: ["127.0.0.0/8", "::1/128"]   # client addresses or networks
  # A non-loopback host needs the PLC's address or network in allow, none wider than /8
  # (IPv6 /16); allow_any: true accepts a wider list (e.g. 0.0.0.0/0) on purpose.
  allow_any: false
  max_clients: 8
  max_line: 256                   # bytes, CR LF included
  idle_timeout_s: 300.0

modbus:
  # Modbus TCP server for PLCs: holding registers, handshake in protocols/modbus.md.
  # Drives the same jobs as the line protocol (one job at a time across both).
  enabled: true
  host: 127.0.0.1
  port: 5502
  allow: ["127.0.0.0/8", "::1/128"]   # client addresses or networks
  allow_any: false         # the same rule as plc.allow_any for a non-loopback host
  max_clients: 4

recipes:
  # Part recipes, one *.yaml file each (number, joint, capture pose, nominal SWP and
  # tolerance, speeds, handoff to the robot job); selected by DETECT 3 / GUIDE 3 or Modbus
  # HR 2. Recipe 0 is this file's motion settings unless a file redefines number 0.
  path: recipes

logging:
  format: auto             # json (journald), console, or auto (console on a TTY)
  level: info              # debug, info, warning, error

sim:
  enabled: true            # start the fake controller in this process, on loopback
  scene: line-steel        # a name under config/scenes/ or a scene file path
  seed: 0
  serial: true             # also serve the RS-232C fallback on a pseudo-terminal
  # How the fake Ethernet Server answers: nx100 (OK: CMD, 4-digit error codes) or dx200
  # (OK:CMD, "ERROR:CMD is not successful(xxxx)."); eserver_keep_alive: false answers NG to
  # CONNECT ... Keep-Alive, as a controller without Keep-Alive sessions does.
  eserver_dialect: nx100
  eserver_keep_alive: true
  # The cell split as deployed: the fake controller runs in its own process (`swpd sim
  # --scene <sim.scene>`; set enabled: false and controller.hses_port / eserver_port to its
  # ports) and the virtual cameras render sim.scene from the pose read over the daemon's
  # own link. Needs controller.host on loopback.
  external: false
  # The simulated rig's true geometry: this calibration file ("" = calibration.path) with
  # the bracket knocked by `knock`; swpd itself keeps using calibration.path.
  calibration: ""
  board:                   # a chessboard (calibration.board's size) fixed in the cell
    enabled: true
    pose: [600.0, -400.0, -250.0, 180.0, 0.0, 0.0]   # base <- board, first inner corner, printed side up
  knock:                   # a knocked camera bracket / refocused lens (docs/calibration.md)
    shift_mm: [0.0, 0.0, 0.0]      # along the tool axes
    turn_deg: [0.0, 0.0, 0.0]      # about the tool axes x, y, z, through the left camera
    focal_pct: 0.0                 # both cameras' focal lengths

archive:
  # Every DETECT and GUIDE (each re-capture included) leaves an entry in <dir>/jobs/: the
  # raw stereo pair, the annotated pair, and record.json (docs/operator.md). Written off
  # the event loop; a full or read-only disk is logged once and the jobs go on.
  dir: ""                  # "": the unit's StateDirectory (systemd sets $STATE_DIRECTORY,
                           # /var/lib/swpd); not under systemd and empty: no archive
                           # (the page shows the jobs of this run, without images)
  keep_jobs: 2000          # the oldest entries beyond this many are deleted; 0 = no archive
  max_bytes: 5000000000    # ... and beyond this many bytes in all
  images: all              # all, refused (only jobs that did not end OK) or none (records only)

http:
  # The operator's page, its JSON API (/api/...) and Prometheus /metrics (docs/operator.md).
  enabled: true
  host: 127.0.0.1          # loopback by default; 0.0.0.0 to serve the shop-floor screen
  port: 8020
  allow: ["127.0.0.0/8", "::1/128"]   # client addresses or networks, like plc.allow
  token: ""                # empty: read-only; set, the page can trigger jobs with this token
  allow_any: false         # with a token on a non-loopback host, allow must name the screens' network
                           # (none wider than /8, IPv6 /16) unless this is true, like plc.allow_any
