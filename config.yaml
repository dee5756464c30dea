# The robot's configuration: every tunable number lives here.
# Units: metres, seconds, m/s; angles in degrees where the key ends in _deg.
# An unknown key, a wrong type or an out-of-range value stops start-up with a
# message naming the key. Select another file with --config PATH; override a
# single value with --set key.sub=value (e.g. --set limits.max_speed=0.2).

body:
  radius: 0.325          # round footprint, 65 cm across (Mobi; a bare Create 2 is 0.17, docs/HARDWARE.md)
  height: 1.35           # top of the collision band (the camera head sits at 1.15-1.35)
  wheelbase: 0.235       # iRobot Create 2 wheel separation
  bumper_arc_deg: 180.0  # the bumper covers the front half of the rim
  bumper_centre_deg: 20.0  # contacts within +-10 deg of ahead press both switches

limits:
  max_speed: 0.30           # m/s, as in the Jose paper
  max_turn_rate_deg: 10.0   # deg/s, as in the Jose paper
  max_accel: 0.5            # m/s^2
  max_turn_accel_deg: 60.0  # deg/s^2
  manual_speed: 0.25        # m/s for the page's Forward/Back buttons
  manual_turn_rate_deg: 10.0
  command_ttl: 0.5          # a held button renews its command every 0.1 s; slack for slow browsers
  stale_camera: 0.6         # s; older images stop autonomous motion
  stale_base: 0.5           # s; an older base state stops all motion

rig:
  stereo:
    # Reference camera of the L-shaped trinocular head. Level (no pitch) with
    # the principal point high in the image, so it sees the floor from about
    # 1 m ahead while vertical edges stay image columns.
    camera:
      width: 320
      height: 240
      fx: 160.0          # 90 deg horizontal field of view, like the Triclops
      fy: 160.0
      cx: 159.5
      cy: 60.0           # horizon row
      position: [0.15, 0.06, 1.15]
      yaw_deg: 0.0
      pitch_deg: 0.0
    baseline_right: 0.12
    baseline_top: 0.12
  colour:
    # Same column rays as the reference camera (same x, y, fx, cx), so colour
    # pixels register with stereo columns; centred horizon to see faces.
    width: 320
    height: 240
    fx: 160.0
    fy: 160.0
    cx: 159.5
    cy: 119.5
    position: [0.15, 0.06, 1.35]
    yaw_deg: 0.0
    pitch_deg: 0.0
  tray:
    width: 160
    height: 120
    fx: 110.0
    fy: 110.0
    cx: null
    cy: null
    position: [0.0, 0.0, 1.30]
    yaw_deg: 0.0
    pitch_deg: 90.0

rates:
  control_hz: 20.0
  camera_hz: 10.0
  ui_hz: 10.0
  trajectory_keep: 4000

sim:
  world: hallway
  start: null             # [x, y, theta_deg] overrides the world's start pose
  seed: 0
  physics_hz: 100.0
  odom_noise_trans: 0.01  # 1 cm per metre of wheel travel (1 sigma)
  odom_noise_rot: 0.01
  image_noise: 2.0        # grey levels, 1 sigma
  brightness_change: 0.0  # e.g. 0.2 for a +-20% slow lighting change
  brightness_period: 60.0
  texel_size: 0.01        # renderer texture resolution, m per texel
  supersample: 5          # rays across each pixel next to an occluding edge (1: one ray per column)
  battery_capacity_mah: 2696.0
  battery_drain_ma: 400.0
  battery_drive_ma: 600.0
  battery_full_mv: 16800.0
  battery_empty_mv: 13200.0

base:
  kind: sim               # sim | create2 | create2-emulator
  watchdog: 0.3           # s without a command -> wheels stop (every base)
  create2:
    port: /dev/ttyUSB0
    baud: 115200
    connect_timeout: 3.0
    reconnect_min: 0.5
    reconnect_max: 8.0
    link_timeout: 0.5       # s without a good sensor frame -> link down
    velocity_window: 0.1    # s of encoder history for the measured speeds

cameras:
  kind: sim               # sim | opencv
  max_frame_age: 0.6
  opencv:
    stereo_layout: side_by_side
    stereo_device: "0"
    right_device: ""
    colour_device: ""
    tray_device: ""
    calibration_left: calib/left.yaml
    calibration_right: calib/right.yaml
    baseline_tolerance: 0.02  # calibrated vs rig.stereo.baseline_right (fraction)
    max_pair_skew: 0.03       # s, two_devices only
    reopen_interval: 1.0      # s between reopen attempts of a silent camera

server:
  host: 0.0.0.0
  port: 8080
  token: ""               # empty: a fresh random token is printed at start-up
  image_scale: 1.0
  image_hz: 5.0           # camera images on the page refresh at most this often
  jpeg_quality: 80
  map_hz: 1.0             # floor maps (occupancy grid, free space) refresh at most this often

perception:
  edges:
    enabled: true
    band_rows: 10         # 1 x 10 vertical averaging filter at the horizon (Mobi)
    psf_sigma: 0.2        # px, lens blur of the step model (pixel box on top); sim renders sharp, a real lens ~0.5
    min_contrast: 6.0     # grey levels
    min_fit: 0.7          # R^2 of the blurred-step fit over the 5-pixel window
    min_quality: 5.0      # goodness of fit x contrast, grey levels
    min_step_gain: 0.0    # step vs ramp residual ratio; 0 = off (2 trades 40% of real-image matches for precision)
    noise: 0.7            # grey levels on the averaged line (2 / sqrt(10) in the sim)
    sigma_floor: 0.03     # px, added in quadrature to the fitted localisation error
    max_sigma: 0.5        # px; worse-localised edges are dropped
    iterations: 2         # Gauss-Newton steps (converged to < 0.01 px)
  edge_stereo:
    max_disparity: 48.0   # px: 0.4 m with fx 160 and a 12 cm baseline
    min_disparity: 0.3    # px: 64 m
    grey_tolerance: 10.0  # grey levels
    flat_std: 2.0         # grey levels (about 3x the averaged line noise)
    bins: 12
    edge_margin: 1.5      # px
    curve_halfwidth: 6.0  # px
    side_min: 0.5
    curve_min: 0.7
    occlusion_weight: 0.6
    link_min: 0.4
    skip_cost: 0.25
    min_score: 0.75
    order_factor: 0.85
    occlusion_tolerance: 1.0  # px of disparity
    confidence_scale: 0.5
    min_confidence: 0.8
    ambiguity_ratio: 0.8
  dense_stereo:
    enabled: true
    num_disparities: 64
    window: 3                 # SAD window, px
    intensity_truncation: 20  # grey levels
    gradient_cap: 15          # Sobel clip, grey levels (0 = grey only)
    p1: 150                   # SGM penalties per camera pair, cost units
    p2: 600
    uniqueness: 5             # percent
    lr_max_diff: 1            # px
    texture_threshold: 0.8    # grey levels per px (image noise alone gives ~0.7 at sigma 2)
    texture_window: 21        # px
    texture_confidence: 0.3   # low-texture pixels need this confidence (0..1)
    speckle_size: 100         # px
    speckle_range: 2.0        # px
    subpixel: equiangular     # parabola | equiangular
    strips: 2                 # matched in parallel (2 cores)
    strip_overlap: 24         # rows
  radial_map:
    min_height: 0.05
    disparity_noise: 0.3      # px
    min_pixels: 4             # pixels that must agree on the nearest surface
    cluster_tolerance: 0.5    # px; the nearest cluster's median is the range
    max_range: 5.0            # m (disparity 3.8 px); the grid uses nothing farther
  visual_compass:            # ORB features correct the odometry's turn (robot.perception.visual_compass)
    enabled: true
    features: 400
    fast_threshold: 7         # grey levels (sim textures are soft)
    border: 15                # px
    max_hamming: 48.0         # bits of 256
    ratio: 0.85
    row_tolerance: 1.5        # px
    min_disparity: 0.5        # px: 38 m
    max_disparity: 48.0       # px: 0.4 m
    track_window_px: 20.0     # px around the odometry's prediction
    track_rows: 4.0           # px
    min_range: 1.5            # m: nearer points move with the translation's error
    window_sigmas: 5.0
    min_window_deg: 1.0
    consensus_deg: 0.15
    min_pairs: 8
    noise_deg: 0.03
    odom_heading_noise_deg: 3.5  # sim: 0.01 per wheel, 0.235 m wheelbase
    odom_rot_noise_deg: 1.5
    odom_trans_noise: 0.01    # sim: 0.01 per wheel
    pixel_sigma: 0.7          # px (ORB keypoints on pyramid levels)
    inlier_px: 2.0            # px
    key_max_travel: 1.0       # m
    key_min_fraction: 0.3

mapping:
  walls:
    door_min_width: 0.6       # m (Mobi: 60 cm)
    door_max_width: 1.4       # m (Mobi: 140 cm)
    wall_similarity: 0.7      # ribbon alike in both images: tentative wall (0..1)
    open_similarity: 0.4      # a ribbon inside a door below this: open door (0..1)
    min_ribbon: 0.1           # m
    max_ribbon: 4.0           # m
    max_angle_sigma_deg: 6.0  # direction error of a tentative wall
    max_depth_sigma: 0.15     # m; worse matches bound no door, add no wall extent
    point_sigma_floor: 0.015  # m (sim: about 1.5 cm at 1-2 m)
    orthogonal: true          # perpendicular walls too (angles modulo 90 deg)
    direction_tolerance_deg: 8.0
    min_direction_support: 2.0  # m of wall to fix the main direction
    start_views: 20           # views averaged at the start (the robot waits for them)
    start_heading_sigma_deg: 0.2
    direction_min_views: 10   # views agreeing on it to fix it after the start (reception: a view of people at a table fixed it 11 deg off)
    direction_min_spread: 1.0  # m between them (views from one spot share its bias)
    heading_correction: true  # the model frame: odometry corrected by the walls
    odom_noise: 0.008         # m after 1 m (sim: 0.01 per wheel / sqrt 2)
    localise_near: 3.0        # m
    localise_gate: 3.0        # sigmas
    max_localise_sigma: 0.3   # m across the spine
    min_spine_views: 5
    min_spine_length: 1.5     # m
    min_localise_points: 4
    compass_min_range: 2.0    # m
    compass_window_deg: 1.0
    compass_window_sigmas: 5.0  # the window in odometry turn sigmas (or compass_window_deg)
    compass_consensus_deg: 0.15 # > 0: the turn most edges agree on within this; 0: unambiguous pairs' median
    compass_grey_tolerance: 40.0
    compass_min_edges: 4
    compass_noise_deg: 0.05
    heading_noise_deg: 3.5    # deg after 1 m (sim: 0.01 per wheel, 0.235 m wheelbase)
    heading_rot_noise_deg: 1.5  # deg after 1 rad turned (sim: wheel noise + 0.01 rad)
    heading_meas_floor_deg: 0.6  # one view's heading error at best (sim: 0.65 deg)
    heading_gate_deg: 6.0
    min_fit_span: 0.5         # m
    spine_gate: 0.08          # m
    spine_separation: 0.3     # m
    spine_sigma_floor: 0.005  # m
    min_spine_support: 2.0    # m
    bin_size: 0.05            # m
    min_wall_votes: 2
    door_contrast: 30.0       # grey levels
    door_max_inner_edges: 2   # a handle, a panel line
    door_max_std: 15.0        # grey levels
    door_floor_check: [0.25, 0.75]  # m: jambs reach the floor, posters do not
    door_spine_distance: 0.12 # m
    door_max_span: 8
    open_depth: 0.3           # m
    door_merge_distance: 0.35 # m
    door_min_observations: 2
    other_merge_distance: 0.2 # m
    other_min_observations: 2
    max_others: 400
    anchor_max_sigma: 0.05    # m: the start views' bearings re-measured by near matches
    anchor_max_range: 8.0     # m from the start camera
    anchor_window_deg: 1.0
    anchor_min_pairs: 1
    anchor_heading_sigma_deg: 1.5  # sim: up to 2.5 deg while turning in place
    anchor_spacing: 0.2       # m of travel between measurements
    landmarks:                # vertical edges seen again correct the whole pose
      enabled: false          # off: office seed 2 (lost from its first scan) collided with it on; see README
      max_range: 3.0          # m from the camera (sim: farther edges come out 2-3 cm near)
      max_sigma: 0.08         # m along the ray
      bearing_sigma_px: 0.25  # px across the ray (edges: about 1/8 px)
      bearing_floor: 0.003    # m across the ray
      systematic_sigma: 0.01  # m that repeats in every view
      gate: 3.0               # sigmas
      grey_tolerance: 40.0    # grey levels, both sides
      search_radius: 0.5      # m
      min_observations: 3
      min_pairs: 3
      min_travel: 3.0         # m driven since first seen ... (the wheels know a short way better)
      min_turn: 2.0           # ... or rad turned: the landmarks are for coming back
      prune_after: 5.0        # s unseen
      max_landmarks: 20000
  free_space:
    resolution: 0.05          # m per cell
    depth_sigmas: 2.0         # matches pulled this many depth sigmas nearer
    min_range: 0.3            # m from the camera
    max_range: 3.5            # m; farther matches are pulled in (the floor bands verify this far)
    spike_depth: 0.5          # m behind both neighbours ...
    spike_angle_deg: 8.0      # ... within this bearing: a spike, cut back
    jump_ratio: 1.3           # far / near range of a depth jump
    wall_margin: 0.06         # m: pose and rasterisation errors (walls are drawn at their faces)
    closed_similarity: 0.7    # ribbons alike in both images close the view (0..1)
    erosion_per_m: 0.0015     # m of motion uncertainty per m driven (vision-corrected)
    erosion_per_rad: 0.001    # m per rad turned (the visual compass)
    low_band_ranges: [2.0, 3.0]  # m: floor distance of each floor band ([] = none; +1.5 ms each)
    low_min_height: 0.08      # m above the floor
    low_join: 2.0             # m (a bench is one object, when its ribbon looks alike)
    low_narrow_gap: 0.6       # m: narrower gaps are joined whatever they look like
    low_depth: 0.5            # m behind a low obstacle's face (a bench's depth)
    low_horizon_gap: 0.3      # m nearer than the horizon's boundary (walls are the horizon's)
    low_shadow_depth: 1.0     # m of earlier free space removed behind a low obstacle
    low_radius: 0.075         # m (a doorway keeps its width for the robot)
    low_min_views: 3
    low_view_spacing: 0.15    # m (+ rad)
    carve_radius: 0.05        # m around a well localised match
    carve_max_sigma: 0.1      # m
    carve_depth: 0.2          # m behind a well localised match (a wall's body)
    confirm_views: 2          # views whose matches mark a cell before a doorway passage gives way to it
    strong_free_views: 0      # views: strongly free cells yield only to repeated solid evidence (0: to anything; README, stop 19)
    verify_baseline: 0.0      # m: solid evidence verified by a view this far away (0: off; README, stop 20)
    verify_views: 20          # views kept for the parallax check
    verify_tolerance: 0.03    # m (+ verify_sigmas depth sigmas)
    verify_sigmas: 2.0
    confirm_range: 3.0        # m: only matches this near confirm (heading error moves far ones)
    initial_size: 20.0        # m
    grow_margin: 5.0          # m
    max_size: 300.0           # m
  occupancy:
    resolution: 0.05          # m per cell
    initial_size: 20.0        # m, square around the first pose
    max_size: 200.0           # m, the grid grows up to this side
    grow_margin: 5.0          # m added around a reading outside the grid
    max_range: 5.0            # m; sim: cells seen only from 5-6 m are mostly wrong
    disparity_sigma: 0.15     # px, 1 sigma (sim: radial-map ranges scatter 0.13-0.2 px)
    range_bias: 0.08          # px: residual near bias of the radial map (sim: +0.08 px measured)
    min_range_sigma: 0.03     # m
    obstacle_depth: 0.2       # m behind a seen surface taken as solid
    hit_full_range: 3.0       # m; farther obstacles give evidence falling as 1/range^2 (sim: fewer false cells)
    hit_sigmas: 2.0           # uncertainty region from 2 sigma before the obstacle
    hit_logodds: 0.65         # largest gain of one reading (p 0.66)
    miss_logodds: 0.4         # loss of one reading plainly before the obstacle (p 0.4)
    min_evidence: 0.1         # weaker changes are dropped
    evidence_repeats: 4.0     # one reading's change e takes a cell at most to 4 e
    edge_columns: 3           # columns each side searched for an occluding edge
    edge_jump: 0.2            # m: obstacles this far behind such an edge are mixed pixels
    occlusion_columns: 16     # widest band taken off an object's left rim (the right camera's occlusion)
    occlusion_spread: 3.0     # band = 3 x the disparity step (sim: +1-3 points precision around people)
    min_logodds: -2.0         # clamp: p >= 0.12, so a freed cell can turn occupied
    max_logodds: 2.5          # clamp: p <= 0.92, so an obstacle that leaves clears
    occupied_threshold: 0.65  # p above: obstacle (ROS map_server default)
    free_threshold: 0.196     # p below: free (ROS map_server default)
    low_obstacle_height: 0.3  # m; free space only where the view reaches this low
    wall_model_pose: true     # readings at the wall model's pose (heading corrected by walls)
    scan_match:               # the grid's own localisation (robot.mapping.scan_match)
      enabled: false          # off: on the simulator it drifts more than the wall model
      max_range: 4.5          # m; farther points are too uncertain to pin the pose
      stride: 2               # every 2nd column
      map_sigma: 0.04         # m
      min_seen: 3.0
      min_hits: 3.0           # surfaces: cells where 3 obstacle points fell ...
      min_hit_fraction: 0.4   # ... in 40% of the readings that saw them
      max_distance: 0.5       # m
      outlier: 0.1            # a point the grid cannot explain costs at most 2.3 nats
      point_weight: 0.3
      search_xy: 0.0          # m: heading only (sim: ~1 mm of position error per frame)
      search_deg: 2.0         # sim: ~0.6 deg (1 sigma) of heading error per 3 cm driven
      angle_step_deg: 0.25
      iterations: 5
      min_points: 20
      min_inliers: 20
      inlier_sigmas: 2.0
      min_information: 2500.0 # 1/m^2: 2 cm standard error
      min_gain: 0.0
      odom_trans_noise: 0.01  # m after 1 m (sim: 0.01 per wheel)
      odom_heading_noise_deg: 3.5  # after 1 m (sim: 0.01 per wheel, 0.235 m wheelbase)
      odom_rot_noise_deg: 1.5 # after 1 rad turned
      prior_floor_m: 0.0005
      prior_floor_deg: 0.1

planning:
  explore:
    max_step: 1.0             # m, longest move
    min_step: 0.3             # m
    step_gain: 1.5            # step = 1.5 x clearance (smaller near obstacles)
    carrot_distance: 5.0      # m: moves aim at the path this far ahead (no zig-zag)
    margin: 0.03              # m beyond the body radius (free space keeps wall_margin too)
    margin_ramp: 0.3          # m
    plan_resolution: 0.1      # m (2 free-space cells)
    preferred_clearance: 0.8  # m
    clearance_weight: 3.0
    look_distance: 2.5        # m
    far_look_distance: 5.0    # m: frontiers in sight from this far when none within look_distance (0: never)
    min_look_distance: 0.6    # m
    look_inside_deg: 25.0     # the frontier 20 deg inside the field of view
    gain_radius: 1.5          # m: a frontier is worth the unknown area this near
    min_frontier: 0.5         # m^2 of unknown area (a doorway into a room counts)
    max_frontier_gain: 6.0    # m^2
    turn_cost_factor: 1.5
    time_offset: 10.0         # s
    choice_tolerance: 0.1
    bifurcation_deg: 45.0
    visited_radius: 0.8       # m
    max_retries: 3
    give_up_time: 90.0        # s
    retry_distance: 0.0       # m: a target whose moves kept stopping is tried once more from this far away (0: never; 2.0: README, stop 17)
    extra_rounds: 1           # tries of the given-up targets before it is done
    settle_time: 2.0          # s (the wall model's start views)
    settle_timeout: 3.0       # s
    initial_scan_deg: 360.0
    scan_step_deg: 45.0
    heading_tolerance_deg: 3.0
    drive_heading_deg: 35.0
    turn_gain: 1.5            # 1/s
    min_turn_rate_frac: 0.1
    arrive_distance: 0.08     # m
    lookahead: 0.3            # m
    bump_radius: 0.2          # m
    backoff_distance: 0.15    # m
    backoff_speed: 0.08       # m/s
    # The doorway set (README, "Doorways"): wall_gap_doorways true,
    # doorway_jamb_clearance 0.06, doorway_confirmed_only true,
    # doorway_leaf_snap 0.15, doorway_speed 0.1, doorway_track true. It gets
    # the robot into rooms, whose localisation then fails: off until that is fixed.
    wall_gap_doorways: false  # doorway-wide gaps between a spine's wall segments are doorways too
    doorway_jamb_clearance: 0.1  # m from each jamb of a found door (at most 0.095 lets a 65 cm robot through 90 cm)
    doorway_confirmed_only: false  # in a passage only low obstacles and confirmed matches are solid
    doorway_depth: 0.4        # m either side of the door's line
    doorway_leaf_snap: 0.0    # m: a segment ending this near a jamb may be the open leaf (0: off) ...
    doorway_leaf_deg: 30.0    # ... within this of the door's normal: the passage runs along it
    doorway_jamb_zone: 0.15   # m: the inflated marks of what stands at a jamb give way to the passage
    door_view_distance: 1.2   # m: a doorway with an unseen far side is looked at square-on from here
    door_view_probe: 0.5      # m: the patch beyond it that tells
    passable_track: false     # true: where the robot's centre has been stays passable (its way out of a room); off: led a lost robot into walls (willow)
    doorway_speed: 0.3        # m/s while the body reaches into a doorway (at max_speed: no limit)
    doorway_track: false      # its track through a doorway stays passable (the way back out of a room it entered)
    track_memory: 15.0        # m: either track is the last 15 m of travel (older points are off by the drift since)
    escape_track: true        # shut in: its own track (clear of matches) is the way out, slowly
    escape_memory: 40.0       # m of travel that track goes back

headless:
  duration: 60.0
  task: drive
  truth_every: 5
