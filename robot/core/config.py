"""The robot's one typed configuration tree, loaded from config.yaml.

Every tunable number of the robot lives in config.yaml; these frozen
dataclasses are its schema. Fields have no defaults on purpose: a key
missing from the file is an error, as is an unknown key, a wrong type or a
value out of range. Each error names the file and the dotted key.

Units: metres, seconds, metres per second; angles in config.yaml are in
degrees (fields ending in ``_deg``) and converted by the code that uses them.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from robot.core.configtool import build, set_dotted, spec, to_dict
from robot.core.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG_PATH = REPO_ROOT / "config.yaml"


# --------------------------------------------------------------------------- body


@dataclass(frozen=True)
class BodyConfig:
    """The round base and what it carries."""

    radius: float = spec(gt=0.05, le=1.0)
    """Radius of the round footprint, m."""
    height: float = spec(gt=0.1, le=3.0)
    """Height of the robot body (collision band top), m."""
    wheelbase: float = spec(gt=0.05, le=1.0)
    """Distance between the drive wheels, m."""
    bumper_arc_deg: float = spec(gt=0.0, le=360.0)
    """Angular extent of the front bumper, centred on +x, degrees."""
    bumper_centre_deg: float = spec(ge=0.0, le=360.0)
    """Central part of the bumper arc where a contact presses both the left and
    the right switch (a head-on hit), centred on +x, degrees (<= bumper_arc_deg)."""


@dataclass(frozen=True)
class LimitsConfig:
    """Speed limits and safety timeouts, enforced by the runtime's safety layer."""

    max_speed: float = spec(gt=0.0, le=0.5)
    """Translation speed limit, m/s (0.30 in the Jose paper)."""
    max_turn_rate_deg: float = spec(gt=0.0, le=180.0)
    """Rotation speed limit, deg/s (10 in the Jose paper)."""
    max_accel: float = spec(gt=0.0, le=5.0)
    """Translational acceleration limit, m/s^2."""
    max_turn_accel_deg: float = spec(gt=0.0, le=720.0)
    """Rotational acceleration limit, deg/s^2."""
    manual_speed: float = spec(gt=0.0, le=0.5)
    """Speed of a manual drive command from the page, m/s (clipped to max_speed)."""
    manual_turn_rate_deg: float = spec(gt=0.0, le=180.0)
    """Turn rate of a manual turn command, deg/s (clipped to max_turn_rate_deg)."""
    command_ttl: float = spec(gt=0.0, le=5.0)
    """A drive command expires after this long without renewal, s."""
    stale_camera: float = spec(gt=0.0, le=10.0)
    """Images older than this stop autonomous motion, s."""
    stale_base: float = spec(gt=0.0, le=10.0)
    """Base state older than this stops all motion, s."""


# --------------------------------------------------------------------------- cameras


@dataclass(frozen=True)
class CameraConfig:
    """One pinhole camera and its mount on the robot."""

    width: int = spec(gt=0, le=4096)
    """Image width, pixels."""
    height: int = spec(gt=0, le=4096)
    """Image height, pixels."""
    fx: float = spec(gt=0.0)
    """Focal length, pixels."""
    fy: float = spec(gt=0.0)
    """Focal length, pixels."""
    cx: float | None = spec()
    """Principal point column, pixels; null = image centre."""
    cy: float | None = spec()
    """Principal point row, pixels; null = image centre. A level camera with a
    small cy looks down without tilting, so vertical edges stay vertical."""
    position: tuple[float, float, float] = spec()
    """Optical centre in the robot frame (x forward, y left, z up), m."""
    yaw_deg: float = spec(ge=-180.0, le=180.0)
    """Viewing direction from robot +x, degrees, counter-clockwise."""
    pitch_deg: float = spec(ge=-90.0, le=90.0)
    """Downward tilt, degrees (the simulator renders level cameras only)."""


@dataclass(frozen=True)
class StereoHeadConfig:
    """The trinocular L-shaped head: reference camera plus right and top."""

    camera: CameraConfig
    """Reference camera; right and top share its intrinsics and orientation."""
    baseline_right: float = spec(gt=0.0, le=1.0)
    """Reference-to-right camera distance, m."""
    baseline_top: float = spec(ge=0.0, le=1.0)
    """Reference-to-top camera distance, m; 0 = a two-camera head."""


@dataclass(frozen=True)
class RigConfig:
    """Every camera on the robot."""

    stereo: StereoHeadConfig
    colour: CameraConfig
    """Colour camera used to find people."""
    tray: CameraConfig
    """Camera looking down at the food tray (its mount is not used)."""


# --------------------------------------------------------------------------- timing


@dataclass(frozen=True)
class RatesConfig:
    """Loop rates of the runtime."""

    control_hz: float = spec(gt=0.0, le=200.0)
    """Runtime tick rate: base read, safety, command, Hz."""
    camera_hz: float = spec(gt=0.0, le=60.0)
    """Sensor set rate (stereo + colour + tray), Hz."""
    ui_hz: float = spec(gt=0.0, le=60.0)
    """Web page render tick, Hz."""
    trajectory_keep: int = spec(gt=1)
    """Number of trajectory points kept for display."""


# --------------------------------------------------------------------------- simulator


@dataclass(frozen=True)
class SimConfig:
    """The built-in simulator."""

    world: str
    """World name (hallway, office, reception), a world YAML path or a
    ROS map_server map.yaml path."""
    start: tuple[float, float, float] | None = spec()
    """Start pose (x m, y m, theta deg) overriding the world's; null = the world's."""
    seed: int = spec(ge=0)
    """Seed of the run's random generator (same seed, same run)."""
    physics_hz: float = spec(gt=0.0, le=2000.0)
    """Kinematics integration rate, Hz."""
    odom_noise_trans: float = spec(ge=0.0, le=0.5)
    """Wheel-odometry noise of each wheel, standard deviation after 1 m of that
    wheel's travel, m per m (fraction). The error is a random walk: after a
    travel d its standard deviation is odom_noise_trans * sqrt(d * 1 m)."""
    odom_noise_rot: float = spec(ge=0.0, le=0.5)
    """Extra heading noise of the odometry, standard deviation after 1 rad of
    true rotation, rad per rad (fraction); also a random walk in the rotation."""
    image_noise: float = spec(ge=0.0, le=50.0)
    """Standard deviation of additive image noise, grey levels."""
    brightness_change: float = spec(ge=0.0, le=1.0)
    """Amplitude of a slow global brightness change (fraction of grey level)."""
    brightness_period: float = spec(gt=0.0)
    """Period of the brightness change, s."""
    texel_size: float = spec(ge=0.002, le=0.05)
    """Renderer texture resolution, m per texel (0.01: sharp down to 0.5 m
    from a wall; larger saves memory and start-up time)."""
    supersample: int = spec(ge=1, le=8)
    """Rays the renderer casts across each pixel next to a discontinuity (a
    wall's end, a jamb, a person's outline), averaged into the pixel (1..8).
    With 1 each column is one ray, so occluding edges jump by whole pixels as
    the robot moves; 5 blends them over the pixel as a real camera does
    (edge position error 0.11 px instead of 0.45)."""
    battery_capacity_mah: float = spec(gt=0.0)
    """Simulated battery capacity, mAh."""
    battery_drain_ma: float = spec(ge=0.0)
    """Idle battery drain, mA."""
    battery_drive_ma: float = spec(ge=0.0)
    """Extra drain at full speed, mA (scaled by speed / limits.max_speed)."""
    battery_full_mv: float = spec(gt=0.0, le=30000.0)
    """Battery voltage when full, mV (a Create 2 pack: about 16800)."""
    battery_empty_mv: float = spec(gt=0.0, le=30000.0)
    """Battery voltage when empty, mV (linear in the charge in between)."""


# --------------------------------------------------------------------------- hardware


@dataclass(frozen=True)
class Create2Config:
    """iRobot Create 2 over a serial port."""

    port: str
    """Device path or pyserial URL (e.g. /dev/ttyUSB0, socket://host:port)."""
    baud: int = spec(gt=0)
    """Serial baud rate (115200 for a Create 2)."""
    connect_timeout: float = spec(gt=0.0, le=30.0)
    """Time allowed for the OI to report the expected mode, s."""
    reconnect_min: float = spec(gt=0.0)
    """First reconnect delay after a disconnect, s (doubles each try); also the
    spacing of attempts to re-enter Safe once the cause of a drop to Passive is gone."""
    reconnect_max: float = spec(gt=0.0)
    """Longest reconnect delay, s."""
    link_timeout: float = spec(ge=0.05, le=10.0)
    """No good sensor frame for this long means the link is down, s (the OI
    streams every 0.015 s); the driver then reconnects."""
    velocity_window: float = spec(ge=0.015, le=2.0)
    """Measured speeds are taken over this much encoder history, s."""


@dataclass(frozen=True)
class BaseConfig:
    """Which mobile base drives the robot."""

    kind: Literal["sim", "create2", "create2-emulator"]
    """sim: the built-in simulator; create2: a real base on create2.port;
    create2-emulator: the serial driver against an emulated base on a pty."""
    watchdog: float = spec(gt=0.0, le=5.0)
    """Every base stops its wheels when no command arrived for this long, s
    (a Create 2 would otherwise drive on forever)."""
    create2: Create2Config


@dataclass(frozen=True)
class OpenCVCamerasConfig:
    """Real cameras through OpenCV VideoCapture."""

    stereo_layout: Literal["side_by_side", "two_devices"]
    """side_by_side: one device delivers left|right in one wide frame."""
    stereo_device: str
    """Device index or path of the stereo (or left) camera."""
    right_device: str
    """Device of the right camera when stereo_layout is two_devices."""
    colour_device: str
    """Device of the colour camera; empty = use the left stereo image."""
    tray_device: str
    """Device of the tray camera; empty = none."""
    calibration_left: str
    """camera_info YAML of the left (reference) camera."""
    calibration_right: str
    """camera_info YAML of the right camera."""
    baseline_tolerance: float = spec(gt=0.0, le=0.5)
    """Largest relative difference between the calibrated baseline and
    rig.stereo.baseline_right accepted at start-up (fraction, 0.02 = 2%)."""
    max_pair_skew: float = spec(gt=0.0, le=1.0)
    """two_devices: largest capture-time difference of a left/right pair, s."""
    reopen_interval: float = spec(gt=0.0, le=60.0)
    """A camera that stopped delivering is reopened this often, s."""


@dataclass(frozen=True)
class CamerasConfig:
    """Where images come from."""

    kind: Literal["sim", "opencv"]
    max_frame_age: float = spec(gt=0.0, le=10.0)
    """Frames older than this are stale and stop motion, s."""
    opencv: OpenCVCamerasConfig


# --------------------------------------------------------------------------- web


@dataclass(frozen=True)
class ServerConfig:
    """The Viser web server."""

    host: str
    """Bind address (0.0.0.0 to reach the page from a laptop)."""
    port: int = spec(ge=0, le=65535)
    """Port; 0 picks a free one."""
    token: str
    """Control token; empty = a fresh random token printed at start-up."""
    image_scale: float = spec(gt=0.0, le=4.0)
    """Display scale of camera images on the page."""
    image_hz: float = spec(gt=0.0, le=60.0)
    """Refresh rate of the camera images on the page, Hz (at most rates.ui_hz)."""
    jpeg_quality: int = spec(ge=1, le=100)
    """JPEG quality of the camera images sent to the page, 1-100."""
    map_hz: float = spec(gt=0.0, le=60.0)
    """Refresh rate of the map images on the page's floor (occupancy grid, merged
    free space), Hz: each refresh that changed sends a whole PNG to every page."""


# --------------------------------------------------------------------------- perception


@dataclass(frozen=True)
class EdgeConfig:
    """Vertical edge detector along the horizon (Mobi)."""

    enabled: bool
    """Run the edge pipeline (edges, edge stereo, wall model, free space)."""
    band_rows: int = spec(ge=1, le=64)
    """Rows of the vertical averaging filter centred on the horizon, pixels (Mobi: 10)."""
    psf_sigma: float = spec(ge=0.05, le=5.0)
    """Gaussian blur of the lens before pixel integration in the step model, pixels."""
    min_contrast: float = spec(gt=0.0, le=255.0)
    """Smallest grey-level step accepted as an edge, grey levels (0-255)."""
    min_fit: float = spec(ge=0.0, le=1.0)
    """Smallest goodness of fit (R^2 of the blurred-step model over 5 pixels), 0..1."""
    min_quality: float = spec(ge=0.0, le=255.0)
    """Smallest quality (goodness of fit x contrast) kept, grey levels."""
    min_step_gain: float = spec(ge=0.0)
    """Smallest ratio of ramp to step residuals over the window (each plus the
    expected noise), >= 0 (0 = off): rejects smooth shading, which a step fits
    almost as well as a ramp does over 5 pixels."""
    noise: float = spec(gt=0.0, le=50.0)
    """Expected noise of the averaged line, grey levels (1 sigma); floor of the
    residual used for the localisation error."""
    sigma_floor: float = spec(ge=0.0, le=2.0)
    """Model-limited localisation error added in quadrature, pixels (1 sigma)."""
    max_sigma: float = spec(gt=0.0, le=5.0)
    """Edges with a larger estimated localisation error are dropped, pixels."""
    iterations: int = spec(ge=1, le=20)
    """Gauss-Newton iterations of the step fit."""


@dataclass(frozen=True)
class EdgeStereoConfig:
    """Edge stereo matcher (Mobi)."""

    max_disparity: float = spec(gt=0.0)
    """Largest disparity searched, pixels."""
    min_disparity: float = spec(ge=0.0)
    """Smallest disparity searched, pixels (sets the farthest depth matched)."""
    grey_tolerance: float = spec(gt=0.0, le=255.0)
    """Grey-level difference giving similarity exp(-1/2) for edge sides and interval
    means, grey levels."""
    flat_std: float = spec(gt=0.0, le=100.0)
    """Grey-level spread below which an interval counts as flat in the comparison
    function (regularises the correlation), grey levels."""
    bins: int = spec(ge=2, le=64)
    """Samples (count) each interval is box-resampled to before comparing; the
    curve window around an edge gets bins/2 per side."""
    edge_margin: float = spec(ge=0.0, le=10.0)
    """Pixels trimmed off both ends of an interval between edges before its grey
    levels are compared, so the edges' blur is left out (at most a quarter of
    the interval)."""
    curve_halfwidth: float = spec(gt=0.0, le=50.0)
    """Half-width of the grey-level curve compared around each edge, pixels."""
    side_min: float = spec(ge=0.0, le=1.0)
    """A pair is proposed when one side's grey similarity reaches this, 0..1."""
    curve_min: float = spec(ge=0.0, le=1.0)
    """... or when its grey-level curve similarity reaches this, 0..1."""
    occlusion_weight: float = spec(ge=0.0, le=1.0)
    """Quality of a match seen alike on one side only (an occluding edge) as a
    fraction of that side's curve similarity, 0..1."""
    link_min: float = spec(ge=0.0, le=1.0)
    """Smallest interval similarity that links a match to a left neighbour match, 0..1."""
    skip_cost: float = spec(ge=0.0, le=1.0)
    """Score lost per neighbour skipped by a link (a marginal edge), quality units."""
    min_score: float = spec(ge=0.0)
    """Smallest summed quality of a group for its matches to be accepted, quality units."""
    order_factor: float = spec(gt=0.0, le=1.0)
    """Preference for left-to-right order, 0..1: a match out of order with a
    better-supported match is kept only if its support times this still
    reaches min_score (1 = no preference)."""
    occlusion_tolerance: float = spec(ge=0.0)
    """A match proposed on one similar side (an occluding edge) is rejected when
    the neighbouring match on its background side is nearer by more than this,
    pixels of disparity."""
    confidence_scale: float = spec(gt=0.0)
    """Margin over the best competing choice that gives confidence 1 - 1/e, quality units."""
    min_confidence: float = spec(ge=0.0, le=1.0)
    """Matches below this confidence are dropped, 0..1."""
    ambiguity_ratio: float = spec(gt=0.0, le=1.0)
    """Competing choices with at least this fraction of a match's group score are
    kept as alternatives, 0..1."""


@dataclass(frozen=True)
class DenseStereoConfig:
    """Dense multi-baseline stereo (Jose's Triclops, after Okutomi and Kanade)."""

    enabled: bool
    """Run dense stereo, the radial map and the occupancy grid."""
    num_disparities: int = spec(ge=2, le=256)
    """Disparities searched, 0 .. num_disparities - 1, pixels."""
    window: int = spec(ge=1, le=15)
    """Side of the square SAD window, pixels (odd, 1..15)."""
    intensity_truncation: int = spec(ge=1, le=255)
    """Cap of one pixel's grey-level absolute difference, grey levels (1..255)."""
    gradient_cap: int = spec(ge=0, le=255)
    """Clip of the 3x3 Sobel derivative along the epipolar direction before its
    absolute difference joins the cost, grey levels (0..255; 0 = grey levels only)."""
    p1: int = spec(ge=0, le=100000)
    """SGM penalty for a 1 px disparity change between neighbours, cost units
    (window-summed grey levels) per camera pair (0..100000)."""
    p2: int = spec(ge=0, le=100000)
    """SGM penalty for a larger disparity jump, cost units per camera pair (>= p1)."""
    uniqueness: int = spec(ge=0, le=100)
    """The second-best cost beyond +-1 px must exceed the best by this much, percent (0..100)."""
    lr_max_diff: int = spec(ge=0, le=16)
    """Largest left-right disparity disagreement kept, pixels (0..16)."""
    texture_threshold: float = spec(ge=0.0, le=50.0)
    """Least mean |derivative| along the epipolar direction(s) over the texture
    window, grey levels per pixel (0..50; 0 = no texture check)."""
    texture_window: int = spec(ge=1, le=31)
    """Side of the window the texture is averaged over, pixels (odd, 1..31)."""
    texture_confidence: float = spec(ge=0.0, le=1.0)
    """A low-texture pixel is kept when its confidence, (second best - best) /
    second best aggregated cost, reaches this (0..1; 1 = drop every low-texture pixel)."""
    speckle_size: int = spec(ge=0, le=10000)
    """Blobs of at most this many pixels are invalidated, pixels (0..10000; 0 = off)."""
    speckle_range: float = spec(ge=0.0, le=16.0)
    """Disparity step between neighbours that separates blobs, pixels (0..16)."""
    subpixel: Literal["parabola", "equiangular"]
    """Curve fitted through the window costs at the best disparity and its two
    neighbours: parabola, or equiangular (V-shaped, suits absolute differences)."""
    strips: int = spec(ge=1, le=16)
    """Horizontal strips matched in parallel threads (1..16); the split is fixed
    by this number, so results do not depend on the machine's cores."""
    strip_overlap: int = spec(ge=0, le=256)
    """Rows above each strip that warm its top-down SGM path up, pixels (0..256)."""


@dataclass(frozen=True)
class RadialMapConfig:
    """Per-column nearest obstacle from the disparity image."""

    min_height: float = spec(ge=0.0, le=1.0)
    """Points below this height are floor, not obstacles, m (0..1)."""
    disparity_noise: float = spec(ge=0.0, le=4.0)
    """Disparity uncertainty used for the floor test: a point is an obstacle only
    if it stays above min_height at disparity +- this, pixels (0..4)."""
    min_pixels: int = spec(ge=1, le=64)
    """An obstacle needs at least this many pixels of its column to agree on its
    disparity (within cluster_tolerance), pixels (1..64)."""
    cluster_tolerance: float = spec(gt=0.0, le=8.0)
    """Half-width of the disparity cluster that makes the column's nearest surface,
    px (0..8). A vertical surface has one depth down a column of a level camera,
    so its pixels cluster; the cluster's median is an unbiased range where the
    column maximum would read short."""
    max_range: float = spec(gt=0.0, le=50.0)
    """Points farther than this from the camera are ignored, m (0..50)."""


@dataclass(frozen=True)
class VisualCompassConfig:
    """Feature visual compass: the turn between views from ORB features
    (robot.perception.visual_compass), fused with the wall model's edge compass."""

    enabled: bool
    """Run it (the wall model then fuses its turn with the edge compass's)."""
    features: int = spec(ge=16, le=5000)
    """ORB keypoints per image (16..5000)."""
    fast_threshold: int = spec(ge=1, le=100)
    """FAST corner threshold, grey levels (1..100)."""
    border: int = spec(ge=7, le=63)
    """ORB patch size and image border, pixels (7..63)."""
    max_hamming: float = spec(ge=1.0, le=256.0)
    """Largest descriptor distance of a match, bits (1..256)."""
    ratio: float = spec(gt=0.0, le=1.0)
    """The best match must be below this times the second best (0..1)."""
    row_tolerance: float = spec(ge=0.0, le=8.0)
    """Row difference of a stereo match (rectified images), pixels (0..8)."""
    min_disparity: float = spec(ge=0.0)
    """Smallest stereo disparity, pixels."""
    max_disparity: float = spec(gt=0.0)
    """Largest stereo disparity, pixels."""
    track_window_px: float = spec(gt=0.0, le=200.0)
    """Half-width of the search around a point's predicted column, pixels (0..200)."""
    track_rows: float = spec(ge=0.0, le=50.0)
    """Half-height of that search, pixels (0..50)."""
    min_range: float = spec(ge=0.0, le=20.0)
    """Only points farther than this from the camera measure the turn, m (0..20)."""
    window_sigmas: float = spec(gt=0.0, le=20.0)
    """Turn corrections searched within this many odometry sigmas (0..20) ..."""
    min_window_deg: float = spec(gt=0.0, le=30.0)
    """... or at least this, degrees (0..30)."""
    consensus_deg: float = spec(gt=0.0, le=5.0)
    """Pairs within this of the correction most agree on count, degrees (0..5)."""
    min_pairs: int = spec(ge=1, le=1000)
    """Agreeing pairs needed for a measurement (1..1000)."""
    noise_deg: float = spec(gt=0.0, le=5.0)
    """Least standard error of a measured turn, degrees (0..5)."""
    odom_heading_noise_deg: float = spec(ge=0.0, le=45.0)
    """Odometry heading error after 1 m driven, degrees (0..45; its search window)."""
    odom_rot_noise_deg: float = spec(ge=0.0, le=45.0)
    """Odometry heading error after 1 rad turned, degrees (0..45)."""
    odom_trans_noise: float = spec(ge=0.0, le=1.0)
    """Odometry translation error per metre driven (0..1; the prior of the motion's translation)."""
    pixel_sigma: float = spec(gt=0.0, le=10.0)
    """Column error of a keypoint, pixels (0..10)."""
    inlier_px: float = spec(gt=0.0, le=50.0)
    """Tracked pairs within this of the refined motion's columns join its final
    fit, pixels (0..50)."""
    key_max_travel: float = spec(ge=0.0, le=20.0)
    """A key view serves until the robot is this far from it, m (0..20; 0: every
    view is the key) ..."""
    key_min_fraction: float = spec(ge=0.0, le=1.0)
    """... and this fraction of its points are still found (0..1)."""


@dataclass(frozen=True)
class PerceptionConfig:
    edges: EdgeConfig
    edge_stereo: EdgeStereoConfig
    dense_stereo: DenseStereoConfig
    radial_map: RadialMapConfig
    visual_compass: VisualCompassConfig


# --------------------------------------------------------------------------- mapping


@dataclass(frozen=True)
class EdgeLandmarkConfig:
    """Vertical edges as point landmarks of the wall model's pose filter
    (robot.mapping.edge_landmarks)."""

    enabled: bool
    """Correct the pose with edges seen before (off: spines and compass only)."""
    max_range: float = spec(gt=0.0, le=20.0)
    """Edges farther from the camera than this are no landmarks, m."""
    max_sigma: float = spec(gt=0.0, le=1.0)
    """Edges more uncertain along their ray than this are no landmarks, m (1 sigma)."""
    bearing_sigma_px: float = spec(gt=0.0, le=5.0)
    """An edge's error across its ray: this many pixels at its range, pixels (1 sigma) ..."""
    bearing_floor: float = spec(gt=0.0, le=0.5)
    """... and at least this, m (1 sigma); along the ray the depth sigma, at
    least ``mapping.walls.point_sigma_floor``."""
    systematic_sigma: float = spec(ge=0.0, le=0.5)
    """An edge's own error that repeats in every view (no number of views
    averages it away), m (1 sigma)."""
    gate: float = spec(gt=0.0, le=10.0)
    """Mahalanobis distance within which an edge is the landmark, sigmas."""
    grey_tolerance: float = spec(ge=0.0, le=510.0)
    """Grey levels of edge and landmark differ by at most this (both sides summed)."""
    search_radius: float = spec(gt=0.0, le=5.0)
    """Landmarks farther than this from every edge of the view are not compared, m."""
    min_observations: int = spec(ge=1)
    """Views that must see a landmark before it corrects the pose (count)."""
    min_pairs: int = spec(ge=1)
    """Pairs a view needs for a pose update (count)."""
    min_travel: float = spec(ge=0.0)
    """A landmark corrects the pose once the robot has driven this far since it
    first saw it ... (over a short way the odometry knows the motion better), m ..."""
    min_turn: float = spec(ge=0.0)
    """... or turned this much, rad."""
    prune_after: float = spec(gt=0.0)
    """Unconfirmed landmarks unseen this long are dropped, s."""
    max_landmarks: int = spec(ge=1)
    """Landmarks kept (the most observed stay), count."""


@dataclass(frozen=True)
class WallModelConfig:
    """Wall spines, walls and doors from edge matches (Mobi)."""

    door_min_width: float = spec(gt=0.0)
    """Narrowest door, m (Mobi: 0.6)."""
    door_max_width: float = spec(gt=0.0)
    """Widest door, m (Mobi: 1.4)."""
    wall_similarity: float = spec(ge=0.0, le=1.0)
    """A ribbon whose grey levels compare at least this alike in both images is a
    tentative wall (and a door whose inside does is closed), 0..1."""
    open_similarity: float = spec(ge=0.0, le=1.0)
    """A door with a ribbon inside below this similarity is open, 0..1 (<= wall_similarity)."""
    min_ribbon: float = spec(ge=0.0, le=5.0)
    """Shortest ribbon taken as a tentative wall, m."""
    max_ribbon: float = spec(gt=0.0, le=20.0)
    """Longest ribbon taken as a tentative wall, m."""
    max_angle_sigma_deg: float = spec(gt=0.0, le=45.0)
    """A tentative wall's direction must be known within this, degrees (1 sigma)."""
    max_depth_sigma: float = spec(gt=0.0, le=5.0)
    """Matches with a larger depth uncertainty bound no door and add no wall
    evidence along a spine (their position along it is poor), m (1 sigma)."""
    point_sigma_floor: float = spec(gt=0.0, le=0.5)
    """Position error added in quadrature to every match, m (1 sigma)."""
    orthogonal: bool
    """Walls run along the main direction and perpendicular to it (folds angles
    modulo 90 degrees); false: along the main direction only."""
    direction_tolerance_deg: float = spec(gt=0.0, le=45.0)
    """A wall ribbon within this of an axis counts as a wall along it, degrees."""
    min_direction_support: float = spec(gt=0.0)
    """Wall length (summed over views) needed to fix the main direction, m."""
    start_views: int = spec(ge=1, le=1000)
    """Views averaged at the start before the main direction is fixed (count)."""
    start_heading_sigma_deg: float = spec(gt=0.0, le=30.0)
    """Views count as start views while the odometry heading uncertainty accumulated
    since the start stays below this, degrees (1 sigma)."""
    direction_min_views: int = spec(ge=1, le=1000)
    """Views that must agree on the main direction (within 3 sigma of their
    consensus) to fix it once the robot has left its start pose; until then the
    robot goes on learning it, each view's error widened by the pose's heading
    error (count)."""
    direction_min_spread: float = spec(ge=0.0, le=100.0)
    """Those views must have been taken from places at least this far apart, m
    (0..100; 0: anywhere)."""
    heading_correction: bool
    """Correct the odometry heading from the wall directions (the model frame);
    false: the model frame is the odometry frame."""
    odom_noise: float = spec(ge=0.0, le=1.0)
    """Odometry position noise along and across the motion, m after 1 m (random walk;
    across, on top of what the heading error causes: slip)."""
    localise_near: float = spec(ge=0.0, le=20.0)
    """Matches within this range of the camera take part in the first round of
    the association with the spines (with the wall ribbons' ends), m."""
    localise_gate: float = spec(gt=0.0, le=10.0)
    """A wall point within this many sigmas of a spine is taken to lie on it."""
    max_localise_sigma: float = spec(gt=0.0, le=1.0)
    """Matches whose error across a spine exceeds this do not correct the pose, m."""
    min_spine_views: int = spec(ge=1)
    """Views that must have seen a spine before it corrects the pose (count)."""
    min_spine_length: float = spec(ge=0.0)
    """... and the length of wall it must span along its direction, m."""
    min_localise_points: int = spec(ge=1)
    """Wall points on known spines needed to correct the pose against them (count);
    with fewer, the heading is corrected from the main direction."""
    compass_min_range: float = spec(ge=0.0, le=50.0)
    """Visual compass: only matches this far from the camera correct the turn
    between views (the nearer ones shift with the translation), m."""
    compass_window_deg: float = spec(gt=0.0, le=30.0)
    """... an edge of the last view within this bearing (or
    ``compass_window_sigmas`` odometry sigmas) of where the odometry predicts
    it is its partner, degrees ..."""
    compass_window_sigmas: float = spec(gt=0.0, le=20.0)
    """The compass's search window in sigmas of the odometry's turn (count):
    the simulated odometry's heading is a random walk of about 0.6 degrees
    per 3 cm step, and a 3-sigma window misses one step in 370."""
    compass_consensus_deg: float = spec(ge=0.0, le=5.0)
    """> 0: the turn is the one that most edges agree on within this, degrees
    (each edge's partner in the window may be ambiguous; the true pairs agree
    to a few hundredths of a degree, the wrong ones scatter); 0: only edges
    with a single candidate both ways count, their median is the turn."""
    compass_grey_tolerance: float = spec(ge=0.0, le=510.0)
    """... when their grey levels (left plus right) differ by at most this, grey levels."""
    compass_min_edges: int = spec(ge=1)
    """... and at least this many unambiguous pairs are needed (count)."""
    compass_noise_deg: float = spec(gt=0.0, le=10.0)
    """Least error of the compass's turn between two views, degrees (1 sigma)."""
    heading_noise_deg: float = spec(ge=0.0, le=30.0)
    """Odometry heading noise while driving, degrees after 1 m (random walk: the
    variance grows with the distance)."""
    heading_rot_noise_deg: float = spec(ge=0.0, le=30.0)
    """Odometry heading noise while turning, degrees after 1 rad turned (random walk)."""
    heading_meas_floor_deg: float = spec(gt=0.0, le=10.0)
    """Least error of one view's heading measurement from the walls, degrees (1 sigma):
    the errors of a view's matches are not independent."""
    heading_gate_deg: float = spec(gt=0.0, le=45.0)
    """Heading measurements farther than this from the prediction are ignored, degrees."""
    min_fit_span: float = spec(ge=0.0, le=20.0)
    """A view's wall group must span this much along its axis to measure the heading, m."""
    spine_gate: float = spec(gt=0.0, le=2.0)
    """Wall ribbons of a view whose offsets differ by less than this form one group
    (one observation of a spine), m."""
    spine_separation: float = spec(ge=0.0, le=2.0)
    """Walls of the same direction and side closer than this are one spine (a
    recessed door stays in its wall): observations merge into the nearest
    spine within it, and spines that converge within it merge, m."""
    spine_sigma_floor: float = spec(gt=0.0, le=0.5)
    """Smallest uncertainty of a spine offset and of one observation, m (1 sigma)."""
    min_spine_support: float = spec(ge=0.0)
    """Wall length observed on a spine before it is reported, m."""
    bin_size: float = spec(gt=0.0, le=1.0)
    """Resolution of the wall evidence along a spine, m."""
    min_wall_votes: int = spec(ge=1)
    """Views that must cover a spine bin for it to be wall (count)."""
    door_contrast: float = spec(ge=0.0, le=255.0)
    """Smallest brightness difference between a door's inside and outside, grey levels."""
    door_max_inner_edges: int = spec(ge=0)
    """A closed door has at most this many edges between its jambs (a handle);
    more make a poster or a picture (count)."""
    door_max_std: float = spec(ge=0.0, le=255.0)
    """... and grey levels that spread at most this much, grey levels (1 sigma)."""
    door_floor_check: tuple[float, float] = spec()
    """Heights above the floor (low, high) between which a door's jambs must show
    as vertical edges in the reference image (a poster hangs higher), m."""
    door_spine_distance: float = spec(gt=0.0, le=1.0)
    """Door jambs lie within this of a spine, m."""
    door_max_span: int = spec(ge=1, le=64)
    """Matches (count) a door may span in the image, jambs included minus one."""
    open_depth: float = spec(gt=0.0, le=10.0)
    """A match inside a door lying this far behind the spine is seen through an
    open doorway, m."""
    door_merge_distance: float = spec(gt=0.0, le=5.0)
    """Doors on one spine whose centres are this close are the same door, m."""
    door_min_observations: int = spec(ge=1)
    """Views that must see a door before it is reported (count)."""
    other_merge_distance: float = spec(gt=0.0, le=2.0)
    """Other objects whose end points are both this close are the same object, m."""
    other_min_observations: int = spec(ge=1)
    """Views that must see an other object before it is reported (count)."""
    max_others: int = spec(ge=0)
    """Other objects kept (count; the least observed are dropped)."""
    anchor_max_sigma: float = spec(ge=0.0, le=1.0)
    """Heading anchor (the start views' bearings, exact because the start pose is):
    later matches at most this uncertain (along their ray, m) are compared with
    the edges of the last start view; 0 switches the anchor off ..."""
    anchor_max_range: float = spec(gt=0.0, le=50.0)
    """... when they lie within this distance of the start camera, m ..."""
    anchor_window_deg: float = spec(gt=0.0, le=10.0)
    """... and within this bearing (seen from the start camera) of a start edge of
    the same sign and grey levels, unambiguously, degrees ..."""
    anchor_min_pairs: int = spec(ge=1)
    """... at least this many pairs in a view give one measurement of the model's
    rotation about the start, which a scalar Kalman filter (prior: one view's
    heading error, ``heading_meas_floor_deg``) turns into a rotation of the
    model (spines, doors, objects, pose) about the start camera (count) ..."""
    anchor_heading_sigma_deg: float = spec(gt=0.0, le=30.0)
    """... counting the robot's heading error as this (the filter's own estimate is
    optimistic while turning): a pair measures the model's rotation only as well
    as this error times the match's distance from the robot over its distance
    from the start camera allows; matches nearer the robot than half their range
    from the start camera only, degrees (1 sigma) ..."""
    anchor_spacing: float = spec(gt=0.0, le=10.0)
    """... taking one measurement per this much travel (a standing robot repeats
    its errors), m."""
    landmarks: EdgeLandmarkConfig
    """Edges seen before as point landmarks of the pose filter."""


@dataclass(frozen=True)
class FreeSpaceConfig:
    """Visual free space from edge matches (Mobi)."""

    resolution: float = spec(gt=0.0, le=1.0)
    """Cell size of the merged free-space raster, m."""
    depth_sigmas: float = spec(ge=0.0, le=10.0)
    """Each match bounds the view's free space this many depth sigmas nearer
    than measured (along its ray)."""
    min_range: float = spec(ge=0.0, le=5.0)
    """A match bounds the free space at least this far from the camera, m."""
    max_range: float = spec(gt=0.0, le=100.0)
    """... and at most this far (farther matches are pulled in), m."""
    spike_depth: float = spec(ge=0.0, le=100.0)
    """A match farther than both neighbours by more than this is a spike, m ..."""
    spike_angle_deg: float = spec(ge=0.0, le=90.0)
    """... when its neighbours are less than this apart in bearing, degrees."""
    jump_ratio: float = spec(ge=1.0, le=100.0)
    """A ribbon whose far end is this many times as far as its near end is a depth
    jump: the free space keeps to the near range across it."""
    wall_margin: float = spec(ge=0.0, le=1.0)
    """Each view's polygon is shrunk by this before it is merged: the errors of
    the pose and of the matches across a wall, and the rasteriser's half cell, m."""
    closed_similarity: float = spec(ge=0.0, le=1.0)
    """A ribbon alike in both images at least this much closes the view (a wall)
    for exploration; so does one too narrow for the robot (0..1)."""
    erosion_per_m: float = spec(ge=0.0, le=1.0)
    """Growth of the motion uncertainty per metre driven, m per m."""
    erosion_per_rad: float = spec(ge=0.0, le=1.0)
    """Growth of the motion uncertainty per radian turned, m per rad."""
    low_band_ranges: tuple[float, ...] = spec()
    """Floor bands, each looking at the floor this far ahead, m (empty = none;
    each band costs an edge detection and matching per view)."""
    low_min_height: float = spec(ge=0.0, le=2.0)
    """A floor-band match this high above the floor (at its lowest) is a low obstacle, m."""
    low_join: float = spec(ge=0.0, le=5.0)
    """Neighbouring low obstacles closer than this are one object when the
    ribbon between them looks alike in both images (a surface), m."""
    low_narrow_gap: float = spec(ge=0.0, le=5.0)
    """... and whatever the ribbon when closer than this (a gap the robot does
    not fit through; wider ones, a doorway, stay open), m."""
    low_depth: float = spec(ge=0.0, le=5.0)
    """A low obstacle seen by its face is taken as this deep behind it (the
    body the view cannot see), m."""
    low_horizon_gap: float = spec(ge=0.0, le=10.0)
    """A floor-band match is a low obstacle only this much nearer than the
    view's boundary on its bearing (what the horizon rays pass over; the wall
    the horizon band sees is the horizon's), m."""
    low_shadow_depth: float = spec(ge=0.0, le=10.0)
    """The floor behind a low obstacle is hidden from the view; a view whose
    horizon rays pass over a known low obstacle also removes earlier free space
    this far behind it (the object's unseen depth), m."""
    low_radius: float = spec(ge=0.0, le=1.0)
    """Low obstacles are kept out of the free space within this, m."""
    low_min_views: int = spec(ge=1, le=255)
    """Views that must see a low obstacle in a cell before it counts (count)."""
    low_view_spacing: float = spec(ge=0.0, le=10.0)
    """Views count as different for low obstacles when the robot moved this far
    since the last one (metres plus radians turned)."""
    carve_radius: float = spec(ge=0.0, le=1.0)
    """Free space within this of a well localised match is removed, m."""
    carve_max_sigma: float = spec(ge=0.0, le=5.0)
    """Matches with a depth uncertainty up to this carve the free space, m (1 sigma)."""
    carve_depth: float = spec(ge=0.0, le=2.0)
    """... and also along their rays this far behind them (the surface's solid
    body: a wall's thickness), m."""
    confirm_views: int = spec(ge=1, le=255)
    """Views whose matches within ``confirm_range`` must mark a cell (and no
    view see it free since) before it is a confirmed obstacle (CONFIRMED),
    count: what a doorway passage of the planner gives way to only once
    confirmed (one stray match does not shut a room; a real object is matched
    in every view)."""
    strong_free_views: int = spec(ge=0, le=255)
    """A cell seen free in this many views (or under the robot's body) is
    strongly free: solid evidence takes its free space only once the cell
    has been marked solid in ``confirm_views`` views since it was last seen
    free, and a closing ribbon never takes floor the body has covered.
    Weaker free space gives way to any well localised match or closing
    ribbon (an earlier view from a worse pose). 0: everything gives way at
    once."""
    verify_baseline: float = spec(ge=0.0, le=2.0)
    """Solid evidence is verified by parallax: a well localised match counts
    towards taking strong free space only when a view whose reference camera
    stood at least this far away, among the last ``verify_views``, had a
    match of the same sign where this one lies, m (CONFIRMED, which the
    planner's doorway passages respect, still counts every near match). A
    false edge where a far edge meets a near occluder (a jamb) slides as the
    cameras move; a real edge stays. Closing ribbons count only between two
    verified matches. 0: every match and ribbon counts (no verification)."""
    verify_views: int = spec(ge=1, le=255)
    """Views kept for the parallax check, count (10 Hz: 2 s with 20)."""
    verify_tolerance: float = spec(ge=0.0, le=1.0)
    """A match is found again within this distance plus ``verify_sigmas``
    times the two matches' combined depth sigma, m (the pose's drift between
    the two views)."""
    verify_sigmas: float = spec(ge=0.0, le=10.0)
    """Depth sigmas of the parallax check's tolerance, count."""
    confirm_range: float = spec(gt=0.0, le=20.0)
    """Only matches this near the camera confirm an obstacle, m: farther ones
    move with the pose's heading error (1 degree is 5 cm at 3 m), more than a
    doorway passage can spare."""
    initial_size: float = spec(gt=0.0, le=1000.0)
    """Side of the raster around the first view, m."""
    grow_margin: float = spec(gt=0.0, le=100.0)
    """The raster grows by at least this on a side a view reaches beyond, m."""
    max_size: float = spec(gt=0.0, le=2000.0)
    """The raster grows up to this on a side, m."""


@dataclass(frozen=True)
class ScanMatchConfig:
    """Localisation of the occupancy grid: each radial map matched against the grid
    built so far (robot.mapping.scan_match), so the grid lives in the odometry frame
    corrected for its drift."""

    enabled: bool
    """Match radial maps against the grid (false: the grid stays in the odometry frame)."""
    max_range: float = spec(gt=0.0, le=50.0)
    """Obstacle points farther than this from the camera are not matched, m (0..50)."""
    stride: int = spec(ge=1, le=64)
    """Every stride-th image column with an obstacle is matched (1..64)."""
    map_sigma: float = spec(gt=0.0, le=1.0)
    """Blur of the map's surfaces added to each point's range error, m (0..1, 1 sigma)."""
    min_seen: float = spec(ge=0.0, le=1000.0)
    """Only points falling in cells that at least this many readings saw are matched
    (0..1000): structure just coming into view is not in the map's surfaces yet, and
    would pull the pose back onto what was seen before."""
    min_hits: float = spec(ge=1.0, le=1000.0)
    """A cell is a surface points are matched to when at least this many obstacle
    points of all readings so far fell in it (1..1000) ..."""
    min_hit_fraction: float = spec(ge=0.0, le=1.0)
    """... in at least this fraction of the readings that saw it (0..1)."""
    max_distance: float = spec(gt=0.0, le=5.0)
    """Distances to the nearest surface cell are capped here, m (0..5)."""
    outlier: float = spec(gt=0.0, le=1.0)
    """Likelihood floor of a point relative to a perfect hit (0..1): a point the grid
    does not explain costs at most -log(outlier)."""
    point_weight: float = spec(gt=0.0, le=1.0)
    """Weight of one point's log likelihood (0..1): neighbouring columns see the same
    surface with correlated errors, so each counts as a fraction of a reading."""
    search_xy: float = spec(ge=0.0, le=2.0)
    """Coarse search reaches this far in x and y around the prediction, m (0..2)."""
    search_deg: float = spec(ge=0.0, le=45.0)
    """Coarse search reaches this far in heading around the prediction, deg (0..45)."""
    angle_step_deg: float = spec(gt=0.0, le=10.0)
    """Heading step of the coarse search, deg (0..10)."""
    iterations: int = spec(ge=0, le=50)
    """Gauss-Newton refinement steps after the coarse search (0..50)."""
    min_points: int = spec(ge=1, le=10000)
    """Radial maps with fewer matchable points are not matched (count)."""
    min_inliers: int = spec(ge=1, le=10000)
    """A match needs this many points within inlier_sigmas of an occupied cell (count)."""
    inlier_sigmas: float = spec(gt=0.0, le=10.0)
    """A point this many of its sigmas from an occupied cell is an inlier (0..10)."""
    min_information: float = spec(gt=0.0, le=1e9)
    """The correction is applied only along pose directions the points pin down to at
    least this information, 1/m^2 (heading scaled by 1 m; 2500 = 2 cm standard error)."""
    min_gain: float = spec(ge=0.0, le=1000.0)
    """A match must raise the points' log likelihood over the prediction's by this (nats)."""
    odom_trans_noise: float = spec(ge=0.0, le=1.0)
    """Odometry position error after 1 m of travel, m (grows with sqrt of the travel)."""
    odom_heading_noise_deg: float = spec(ge=0.0, le=90.0)
    """Odometry heading error after 1 m of travel, deg (grows with sqrt of the travel)."""
    odom_rot_noise_deg: float = spec(ge=0.0, le=90.0)
    """Odometry heading error after 1 rad turned, deg (grows with sqrt of the turn)."""
    prior_floor_m: float = spec(gt=0.0, le=1.0)
    """Smallest position uncertainty of the prediction, m."""
    prior_floor_deg: float = spec(gt=0.0, le=45.0)
    """Smallest heading uncertainty of the prediction, deg."""


@dataclass(frozen=True)
class OccupancyConfig:
    """Occupancy grid from radial maps (Jose), log-odds form, grid frame (the odometry
    frame corrected by the wall model's heading and/or scan matching)."""

    resolution: float = spec(gt=0.0, le=1.0)
    """Cell size, m (0..1; default 5 cm)."""
    initial_size: float = spec(ge=1.0, le=1000.0)
    """Side of the square grid first allocated around the first pose, m (1..1000)."""
    max_size: float = spec(ge=1.0, le=2000.0)
    """The grid grows as the robot explores but never beyond this side, m (1..2000,
    >= initial_size); readings beyond are dropped."""
    grow_margin: float = spec(ge=0.0, le=100.0)
    """A reading outside the grid grows it to cover the reading plus this margin, m (0..100)."""
    max_range: float = spec(gt=0.0, le=50.0)
    """Radial-map ranges beyond this are not used, m (0..50): a farther obstacle adds
    nothing and its ray frees space only up to here."""
    disparity_sigma: float = spec(gt=0.0, le=4.0)
    """Disparity error of a radial-map range, 1 sigma, pixels (0..4): the range
    uncertainty is range^2 / (fx * baseline_right) * disparity_sigma."""
    range_bias: float = spec(ge=-2.0, le=2.0)
    """Mean disparity error of a radial-map range, pixels (-2..2; positive = ranges come
    out short): the obstacle is expected at the depth of disparity
    fx * baseline_right / range - range_bias."""
    min_range_sigma: float = spec(gt=0.0, le=1.0)
    """Floor of the range uncertainty, m (0..1)."""
    obstacle_depth: float = spec(gt=0.0, le=2.0)
    """How far an obstacle is taken to extend behind its seen surface, m (0..2);
    farther behind, a reading says nothing (occluded)."""
    hit_full_range: float = spec(gt=0.0, le=100.0)
    """Obstacle evidence of readings farther than this falls with the square of
    their range (their surface is known only that well), m."""
    hit_sigmas: float = spec(ge=0.5, le=5.0)
    """The obstacle's uncertainty region starts this many range sigmas before the
    expected range and ends obstacle_depth behind it; nearer, the ray is plainly
    free (0.5..5)."""
    hit_logodds: float = spec(gt=0.0, le=5.0)
    """Largest log-odds one reading adds to a cell (0..5)."""
    miss_logodds: float = spec(gt=0.0, le=5.0)
    """Log-odds one reading removes from a cell plainly before the obstacle; less in
    the uncertainty region (0..5)."""
    min_evidence: float = spec(ge=0.0, le=5.0)
    """Changes weaker than this log-odds are not applied (0..5)."""
    evidence_repeats: float = spec(ge=1.0, le=100.0)
    """A reading that changes a cell by e moves its log-odds no further than
    evidence_repeats * e (1..100): readings at 10 Hz from nearly one viewpoint are
    not independent, so weak evidence repeated many times must not pile up into
    certainty; evidence of the other sign still moves the cell at once."""
    edge_columns: int = spec(ge=0, le=32)
    """Columns each side searched for an occluding edge (0..32; 0 = no edge test)."""
    edge_jump: float = spec(gt=0.0, le=10.0)
    """An obstacle farther than one within edge_columns by more than this lies just
    beyond an occluding edge, where stereo windows mix foreground and background
    depths: it adds no obstacle evidence and its ray frees space only up to the
    occluder's range less the margin, m (0..10)."""
    occlusion_columns: int = spec(ge=0, le=32)
    """Widest occlusion band taken off a foreground object's left rim, columns
    (0..32; 0 = off): see occlusion_spread."""
    occlusion_spread: float = spec(gt=0.0, le=10.0)
    """Just left of a foreground object's left edge the right camera cannot see
    the background (a band as wide as the disparity step) and the matcher
    spreads the foreground's disparity over it: the first occlusion_spread x
    (step, px) columns of the object add no obstacle evidence and free space
    only up to their range less the margin, when the object goes on beyond
    them (a thinner object keeps its columns) (0..10)."""
    min_logodds: float = spec(ge=-20.0, lt=0.0)
    """Lower clamp of a cell's log-odds (-20..0): bounds how sure a cell can become
    free, so that it turns occupied again when something moves in."""
    max_logodds: float = spec(gt=0.0, le=20.0)
    """Upper clamp of a cell's log-odds (0..20): bounds how sure a cell can become
    occupied, so that it clears again when the obstacle leaves."""
    occupied_threshold: float = spec(gt=0.5, lt=1.0)
    """Probability above which a cell is an obstacle (0.5..1; ROS map_server: 0.65)."""
    free_threshold: float = spec(gt=0.0, lt=0.5)
    """Probability below which a cell is free (0..0.5; ROS map_server: 0.196)."""
    low_obstacle_height: float = spec(ge=0.0, le=2.0)
    """Free space is claimed only where the stereo view reaches down to this height
    above the floor, m (0..2): nearer to the camera a level head looks over low
    obstacles (with the default head 0.3 m is seen from 0.76 m on)."""
    wall_model_pose: bool
    """Place readings at the wall model's pose (odometry with its heading corrected by
    the walls) when the edge stages run, rather than at the raw odometry pose."""
    scan_match: ScanMatchConfig
    """Localisation of the grid by scan matching (its frame: odometry corrected)."""


@dataclass(frozen=True)
class MappingConfig:
    walls: WallModelConfig
    free_space: FreeSpaceConfig
    occupancy: OccupancyConfig


# --------------------------------------------------------------------------- planning


@dataclass(frozen=True)
class ExploreConfig:
    """Exploration planner (Mobi, plus frontier preference)."""

    max_step: float = spec(gt=0.0)
    """Longest single move, m."""
    min_step: float = spec(gt=0.0)
    """Shortest step planned (unless the path ends sooner), m."""
    step_gain: float = spec(gt=0.0)
    """Step length per metre of clearance at the robot (smaller steps near obstacles)."""
    carrot_distance: float = spec(ge=0.0, le=20.0)
    """Each move heads for the path point this far along the path (or the
    nearest farther than a step) when the straight step towards it is clear, m."""
    margin: float = spec(ge=0.0, le=1.0)
    """Clearance beyond the body radius a move keeps from anything not known free, m."""
    margin_ramp: float = spec(gt=0.0, le=5.0)
    """Distance over which the margin builds up from the robot's start of a move
    (where the robot already is, the body radius suffices), m."""
    plan_resolution: float = spec(gt=0.0, le=1.0)
    """Cell size of the path search, m (a multiple of the free-space resolution)."""
    preferred_clearance: float = spec(gt=0.0, le=10.0)
    """Paths are penalised where the clearance is below this (keep to the middle), m."""
    clearance_weight: float = spec(ge=0.0)
    """Extra path cost where the clearance is zero, per metre of path (0 = shortest)."""
    look_distance: float = spec(gt=0.0, le=20.0)
    """A frontier is looked at from at most this far, m."""
    far_look_distance: float = spec(ge=0.0, le=20.0)
    """With no frontier in sight from a reachable cell within ``look_distance``,
    frontiers are looked at from up to this far (m; 0: never). A view from
    farther re-sees the cells between: a stray mark that narrowed the way there
    (a far match misplaced by the pose error of a view from inside a room) is
    cleared where the new view sees free floor."""
    min_look_distance: float = spec(ge=0.0, le=20.0)
    """... and from at least this far (the camera sees nothing nearer), m."""
    gain_radius: float = spec(gt=0.0, le=10.0)
    """A frontier cluster's value is the unknown area within this of it (and
    nearer to it than to another cluster), at most its length times this, m."""
    look_inside_deg: float = spec(ge=0.0, le=90.0)
    """At a target the robot turns until the frontier lies within this of its
    heading (the camera sees 45 degrees either side), degrees."""
    min_frontier: float = spec(ge=0.0)
    """Frontier clusters of a smaller value are ignored, m^2."""
    max_frontier_gain: float = spec(gt=0.0)
    """A frontier's value counts up to this, m^2."""
    turn_cost_factor: float = spec(ge=0.0, le=10.0)
    """Turning on the spot counts this many times its duration in a target's cost
    (a turn to look aside is usually followed by a turn back)."""
    time_offset: float = spec(gt=0.0)
    """Added to the time to reach a frontier before dividing its value by it, s
    (larger: prefer long frontiers over near ones)."""
    choice_tolerance: float = spec(ge=0.0, le=1.0)
    """Targets within this fraction of the best value are nearly as good ..."""
    bifurcation_deg: float = spec(ge=0.0, le=180.0)
    """... and when such targets lie in directions this far apart the free space
    bifurcates: one branch is chosen at random (seeded), degrees."""
    visited_radius: float = spec(ge=0.0, le=10.0)
    """A viewpoint looked from is not used again within this, and frontier cells
    within this of a point looked at twice are not targeted again, m."""
    max_retries: int = spec(ge=0, le=20)
    """Targets tried in turn on one plan when the first step to the best one fails."""
    give_up_time: float = spec(gt=0.0)
    """A target not reached within this is given up, s."""
    retry_distance: float = spec(ge=0.0, le=100.0)
    """A target given up because its moves were stopped ``max_retries`` times by
    the free-space check is tried once more when the robot is this far from
    where it gave it up, m (0: never)."""
    extra_rounds: int = spec(ge=0, le=100)
    """When nothing is left but given-up targets and used viewpoints, they are
    all tried again this many times (the free space has grown since) before
    the exploration ends."""
    settle_time: float = spec(ge=0.0, le=60.0)
    """The robot stands still this long at the start (the wall model takes its
    reference from the first views), s."""
    settle_timeout: float = spec(ge=0.0, le=120.0)
    """... and at most this long while the wall model is not ready, s."""
    initial_scan_deg: float = spec(ge=0.0, le=720.0)
    """Rotation on the spot after settling, to look around, degrees."""
    scan_step_deg: float = spec(gt=0.0, le=360.0)
    """Rotation on the spot when there is nothing to move to, before replanning, degrees."""
    heading_tolerance_deg: float = spec(gt=0.0, le=45.0)
    """A turn on the spot ends within this of its heading, degrees."""
    drive_heading_deg: float = spec(gt=0.0, le=90.0)
    """Beyond this heading error the robot turns on the spot instead of driving, degrees."""
    turn_gain: float = spec(gt=0.0)
    """Turn rate per radian of heading error, 1/s (clipped to the turn-rate limit)."""
    min_turn_rate_frac: float = spec(ge=0.0, le=1.0)
    """Least turn rate of a turn on the spot, fraction of the limit."""
    arrive_distance: float = spec(gt=0.0, le=1.0)
    """A move ends within this of its waypoint, m."""
    lookahead: float = spec(gt=0.0, le=5.0)
    """The next move is planned this far before the waypoint (no stop in between), m."""
    bump_radius: float = spec(gt=0.0, le=2.0)
    """Radius of the obstacle remembered where the robot bumped, m."""
    backoff_distance: float = spec(ge=0.0, le=2.0)
    """Distance backed off after a bump, m."""
    backoff_speed: float = spec(gt=0.0, le=1.0)
    """Speed of backing off, m/s."""
    doorway_jamb_clearance: float = spec(ge=0.0, le=0.5)
    """Distance a doorway passage keeps from each jamb of a door the wall
    model found (or of a doorway-wide gap between its wall segments), m: the
    jambs' position error and an open leaf's thickness at the hinge. At most
    (width - diameter - 2 ``margin``) / 2: above 9.5 cm a 90 cm doorway is
    closed to a 65 cm robot."""
    doorway_depth: float = spec(ge=0.0, le=2.0)
    """Extent of a doorway passage either side of the door's line, m."""
    wall_gap_doorways: bool
    """Doorway-wide gaps (``mapping.walls`` door widths) between the wall
    model's segments of a spine are doorways too, found by the door rules or
    not (a leaf seen edge-on, a door whose look did not match)."""
    doorway_confirmed_only: bool
    """Inside a doorway passage only low obstacles and confirmed matches
    (``mapping.free_space.confirm_views``) are solid: a stray match or a
    closing ribbon across the opening does not shut a room."""
    doorway_leaf_snap: float = spec(ge=0.0, le=1.0)
    """A segment with an end this near a jamb may be the open door's leaf, m
    (0: no passage runs on along a leaf)."""
    doorway_leaf_deg: float = spec(ge=0.0, le=60.0)
    """... when within this of the door's normal, deg: the passage then runs on
    along the leaf to its free end."""
    door_view_distance: float = spec(gt=0.0, le=5.0)
    """A doorway whose far side is still unseen is looked at square-on from
    this far in front of its centre, m."""
    door_view_probe: float = spec(gt=0.0, le=5.0)
    """Radius of the patch beyond the doorway (behind its passage) whose
    seen fraction tells whether the far side is still unseen, m."""
    doorway_jamb_zone: float = spec(ge=0.0, le=1.0)
    """Within this of a doorway passage's sides, the free space's solid marks
    are the inflated ones of what stands at the jambs (their feet, an open
    door's leaf) and give way to the passage, m."""
    passable_track: bool
    """Where the robot's centre has been stays passable for it (unless a
    bump or an obstacle grid blocks it): its way back out of a room."""
    doorway_speed: float = spec(gt=0.0, le=2.0)
    """Speed limit while the body reaches into a doorway's passage, m/s:
    centimetres a side, so more views per centimetre, and a stop within a
    centimetre (at or above ``limits.max_speed``: no limit)."""
    doorway_track: bool
    """The robot's track through a doorway (between its jambs, within the
    door's width of its line) stays passable for it (unless a bump or an
    obstacle grid blocks it): its way back out of the room it came into."""
    track_memory: float = spec(gt=0.0, le=1000.0)
    """The track kept passable is the last this much of travel, m: older
    points are off by the pose's drift since (a way back through a wall)."""
    escape_track: bool
    """When no frontier is reachable after a full turn (shut into a room by
    marks that narrowed its doorway after the robot came through) or there
    is no room to move where it stands, the robot's track of the last
    ``escape_memory`` of travel counts as passable, at ``doorway_speed``,
    until it has looked at a target (what was given up from where it is
    gets another try): the way it came in is the way out. Not
    where a match has been seen within its reach since (a jamb where the
    pose has drifted since, someone in the way); low obstacles on it are the
    floor band's errors (it drove over that floor). Off: the exploration is
    done there."""
    escape_memory: float = spec(gt=0.0, le=1000.0)
    """The track an escape may follow is the last this much of travel, m."""


@dataclass(frozen=True)
class PlanningConfig:
    explore: ExploreConfig


# --------------------------------------------------------------------------- headless


@dataclass(frozen=True)
class HeadlessConfig:
    """Headless runs and their report."""

    duration: float = spec(gt=0.0)
    """Default simulated duration of a headless run, s."""
    task: Literal["drive", "explore", "idle"]
    """Default task of a headless run."""
    truth_every: int = spec(ge=1)
    """Evaluate against ground truth every N sensor sets."""


@dataclass(frozen=True)
class Config:
    """The whole robot."""

    body: BodyConfig
    limits: LimitsConfig
    rig: RigConfig
    rates: RatesConfig
    sim: SimConfig
    base: BaseConfig
    cameras: CamerasConfig
    server: ServerConfig
    perception: PerceptionConfig
    mapping: MappingConfig
    planning: PlanningConfig
    headless: HeadlessConfig


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Config:
    """Load and check config.yaml (or ``path``), then apply dotted overrides.

    ``overrides`` maps dotted keys to values, e.g. ``{"sim.seed": 3}``; they
    are checked exactly like keys in the file.
    """
    p = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    data = read_config_data(p)
    if overrides:
        data = copy.deepcopy(data)
        for key, value in overrides.items():
            set_dotted(data, key, value)
    return build(Config, data, str(p))


def read_config_data(path: Path) -> dict[str, Any]:
    """Parse a config YAML file into plain data, with file-naming errors."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(path, "", f"cannot read: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(path, where, f"not valid YAML: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(data, dict):
        raise ConfigError(path, "", "expected a mapping of sections at the top level")
    return data


def parse_override(text: str) -> tuple[str, Any]:
    """Parse a ``--set key=value`` option; the value is read as YAML."""
    if "=" not in text:
        raise ConfigError("command line", text, "expected KEY=VALUE")
    key, raw = text.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        value = raw
    return key.strip(), value


def config_as_dict(cfg: Config) -> dict[str, Any]:
    """The config as plain data (for reports and display)."""
    return to_dict(cfg)
