"""Exploration planner: rotation in front of a blank wall, never leaving free
space (over many random situations), frontiers, the end, obstacles, bumps."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.mapping.free_space import CONFIRMED, FREE, LOW, OBSTACLE, RIBBON, SEEN, FreeSpace
from robot.planning import raster
from robot.planning.explore import ExplorePlanner, ExploreStep, passage_box, wall_gaps

RES = 0.05
RADIUS = 0.325


def make_free(
    free: np.ndarray, t: float, obstacle: np.ndarray | None = None, seen: np.ndarray | None = None
) -> FreeSpace:
    cells = np.zeros(free.shape, np.uint8)
    cells[free] |= FREE
    cells[seen if seen is not None else free] |= SEEN
    if obstacle is not None:
        cells[obstacle] |= OBSTACLE
    return FreeSpace(t, np.zeros((0, 2)), cells, (0.0, 0.0), RES, SE2(), 0.0)


def disc(shape: tuple[int, int], centre: tuple[float, float], radius: float) -> np.ndarray:
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    cx, cy = centre[0] / RES - 0.5, centre[1] / RES - 0.5
    return (xx - cx) ** 2 + (yy - cy) ** 2 <= (radius / RES) ** 2


@pytest.fixture()
def planner(config: Config) -> ExplorePlanner:
    return ExplorePlanner(config.planning.explore, config.limits, RADIUS, np.random.default_rng(1))


# The doorway set of planning.explore (off by default; README, "Doorways").
DOORWAY_SET: dict[str, object] = {
    "wall_gap_doorways": True,
    "doorway_jamb_clearance": 0.06,
    "doorway_confirmed_only": True,
    "doorway_leaf_snap": 0.15,
    "doorway_speed": 0.1,
    "doorway_track": True,
}


def no_scan_planner(config: Config, **overrides: object) -> ExplorePlanner:
    """A planner that skips the initial look around (seed 0), with ``overrides``
    of its config."""
    return ExplorePlanner(
        dataclasses.replace(config.planning.explore, initial_scan_deg=0.0, **overrides),  # type: ignore[arg-type]
        config.limits,
        RADIUS,
        np.random.default_rng(0),
    )


@dataclass
class Drive:
    """Integrates the planner's commands (unicycle at the control rate)."""

    planner: ExplorePlanner
    pose: SE2
    free: FreeSpace
    dt: float = 0.05
    t: float = 0.0

    def step(self, **kw: object) -> ExploreStep:
        self.t += self.dt
        # A new free space (same cells) every two ticks, like the camera rate.
        if round(self.t / self.dt) % 2 == 0:
            self.free = dataclasses.replace(self.free, t=self.t)
        out = self.planner.update(self.t, self.pose, self.free, **kw)  # type: ignore[arg-type]
        v, w = out.command.v, out.command.w
        self.pose = self.pose @ SE2(v * self.dt, 0.0, w * self.dt)
        return out


def test_blank_wall_makes_it_rotate(planner: ExplorePlanner) -> None:
    """Mobi pointed at a blank wall: no edges, free space = the footprint only."""
    shape = (120, 120)
    fp = disc(shape, (3.0, 3.0), RADIUS)
    drive = Drive(planner, SE2(3.0, 3.0, 0.0), make_free(fp, 0.0))
    outs = [drive.step() for _ in range(400)]
    moving = [o for o in outs if o.mode != "settle"]
    assert moving, "never left the start"
    assert all(o.command.v == 0.0 for o in outs)
    assert sum(abs(o.command.w) > 0 for o in moving) > 0.8 * len(moving)
    assert drive.pose.distance_to(SE2(3.0, 3.0, 0.0)) < 1e-9


def random_world(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, SE2]:
    """A random free space: rooms and corridors (rectangles), partly walled."""
    shape = (160, 160)  # 8 m x 8 m
    free = np.zeros(shape, dtype=np.uint8)
    for _ in range(int(rng.integers(2, 6))):
        w, h = rng.uniform(0.9, 4.0, 2) / RES
        x0, y0 = rng.uniform(0.5, 7.5 - w * RES), rng.uniform(0.5, 7.5 - h * RES)
        cv2.rectangle(
            free, (int(x0 / RES), int(y0 / RES)), (int(x0 / RES + w), int(y0 / RES + h)), 1, -1
        )
    free_b = free.astype(bool)
    clear = raster.clearance(free_b, RES)
    ok = np.argwhere(clear >= RADIUS + 0.1)
    r, c = ok[int(rng.integers(ok.shape[0]))]
    pose = SE2((c + 0.5) * RES, (r + 0.5) * RES, float(rng.uniform(-math.pi, math.pi)))
    # Walls around part of it (the rest borders unexplored space).
    ring = cv2.dilate(free, np.ones((3, 3), np.uint8)).astype(bool) & ~free_b
    # Walled on one side of a random line; open (unexplored) on the other.
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    a = rng.uniform(0, 2 * math.pi)
    walled = ring & ((xx - 80) * math.cos(a) + (yy - 80) * math.sin(a) > 0)
    return free_b, walled, pose


@pytest.mark.parametrize("seed", range(12))
def test_never_leaves_free_space(config: Config, seed: int) -> None:
    rng = np.random.default_rng(seed)
    free, walled, pose = random_world(rng)
    fs = make_free(free, 0.0, obstacle=walled)
    clear = raster.clearance(free, RES)
    planner = ExplorePlanner(
        dataclasses.replace(config.planning.explore, initial_scan_deg=45.0),
        config.limits,
        RADIUS,
        np.random.default_rng(seed),
    )
    drive = Drive(planner, pose, fs)
    travelled = 0.0
    for _ in range(700):
        before = drive.pose
        drive.step()
        travelled += before.distance_to(drive.pose)
        c = raster.values_at(clear, (0.0, 0.0), RES, drive.pose.translation[None])[0]
        # The body's disc stays inside free space (half a cell of rasterisation).
        assert c >= RADIUS - 0.5 * RES, f"left free space at {drive.pose} (clearance {c:.3f})"
    MOVED[seed] = travelled


MOVED: dict[int, float] = {}


def test_random_situations_do_move() -> None:
    """The property above is not vacuous: most random situations drive somewhere."""
    if len(MOVED) < 12:
        pytest.skip("needs the random-situation runs first")
    assert sum(d > 0.5 for d in MOVED.values()) >= 3, MOVED


def test_prefers_the_branch_that_leads_somewhere(config: Config) -> None:
    """A T junction: the left branch ends at a wall, the right one in unexplored space."""
    shape = (200, 200)
    free = np.zeros(shape, dtype=bool)
    free[90:110, 20:100] = True  # stem along x (1 m wide), x 1..5
    free[30:170, 100:120] = True  # cross bar along y
    wall = np.zeros(shape, dtype=bool)
    wall[28:30, 100:120] = True  # the bottom branch is closed
    wall[89, 20:100] = wall[110, 20:100] = True
    wall[30:170, 120] = True
    wall[30:90, 99] = wall[110:170, 99] = True
    wall[90:110, 19] = True
    planner = no_scan_planner(config)
    drive = Drive(planner, SE2(2.0, 5.0, 0.0), make_free(free, 0.0, obstacle=wall))
    lowest = drive.pose.y
    for _ in range(1200):
        drive.step()
        lowest = min(lowest, drive.pose.y)
    assert drive.pose.y > 5.5, f"went the wrong way: {drive.pose}"
    assert lowest > 4.0, "explored the closed branch"


def test_done_when_nothing_new_is_reachable(config: Config) -> None:
    """A closed room, all seen: it looks around once, then stops."""
    shape = (100, 100)
    free = np.zeros(shape, dtype=bool)
    free[20:80, 20:80] = True
    wall = cv2.dilate(free.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool) & ~free
    planner = ExplorePlanner(
        config.planning.explore, config.limits, RADIUS, np.random.default_rng(0)
    )
    drive = Drive(planner, SE2(2.5, 2.5, 0.0), make_free(free, 0.0, obstacle=wall))
    outs = []
    for _ in range(int(120 / drive.dt)):
        outs.append(drive.step())
        if outs[-1].done:
            break
    assert outs[-1].done, outs[-1].status
    assert "done" in outs[-1].status
    assert outs[-1].command.v == 0.0 and outs[-1].command.w == 0.0
    # Once done it stays done.
    assert drive.step().done


@pytest.mark.parametrize("seen_through", [True, False])
def test_a_wall_segment_across_seen_free_space_hides_nothing(
    config: Config, seen_through: bool
) -> None:
    """A corridor (y 1..3) seen free up to x 9.5, unexplored beyond; the wall
    model's segments run along its walls and one crosses it at x 9.0 (a spine
    along an open door's leaf, drawn on). Where the free space lies across
    that segment, views have seen through it: the frontier beyond is still
    in sight and the robot goes for it. Where the corridor really ends at it
    (the cells along it not free), nothing lies beyond."""
    shape = (80, 200)
    free = np.zeros(shape, dtype=bool)
    free[20:60, 2:190] = True
    if not seen_through:
        free[20:60, 178:182] = False  # the corridor ends in a wall at x 9.0
    wall = np.zeros(shape, dtype=bool)
    wall[19, :190] = wall[60, :190] = wall[20:60, 1] = True
    closed = np.array(
        [[[0.05, 0.97], [9.5, 0.97]], [[0.05, 3.03], [9.5, 3.03]], [[9.0, 0.5], [9.0, 3.5]]]
    )
    planner = no_scan_planner(config)
    drive = Drive(planner, SE2(2.0, 2.0, 0.0), make_free(free, 0.0, obstacle=wall))
    farthest = drive.pose.x
    for _ in range(2400):
        out = drive.step(closed=closed)
        farthest = max(farthest, drive.pose.x)
        if out.done or farthest > 7.0:
            break
    assert (farthest > 7.0) == seen_through, f"farthest x {farthest:.2f} ({out.status})"


@dataclass(frozen=True)
class Grid:
    occupied: np.ndarray
    origin: tuple[float, float]
    resolution: float


def test_obstacle_grid_blocks_paths(config: Config) -> None:
    """A corridor into unexplored space, blocked by an occupied grid cell row
    (what the occupancy grid sees of a low table): the planner does not pass it."""
    shape = (60, 200)
    free = np.zeros(shape, dtype=bool)
    free[10:50, 0:200] = True
    seen = free.copy()
    wall = np.zeros(shape, dtype=bool)
    wall[9, :] = wall[50, :] = True
    grid = Grid(np.ones((40, 2), dtype=bool), (4.0, 0.5), 0.05)  # x 4.0..4.1 across the corridor
    planner = no_scan_planner(config)
    drive = Drive(planner, SE2(1.0, 1.7, 0.0), make_free(free, 0.0, obstacle=wall, seen=seen))
    for _ in range(1500):
        drive.step(obstacles=[grid])
        assert drive.pose.x < 4.0 - RADIUS + 0.03


def test_bump_backs_off(config: Config) -> None:
    shape = (100, 100)
    free = np.zeros(shape, dtype=bool)
    free[10:90, 10:90] = True
    planner = ExplorePlanner(
        config.planning.explore, config.limits, RADIUS, np.random.default_rng(0)
    )
    drive = Drive(planner, SE2(2.5, 2.5, 0.0), make_free(free, 0.0))
    drive.step()
    out = drive.step(bumped=True)
    assert out.mode == "backoff"
    assert drive.step(bumped=True).command.v < 0.0


def test_determinism_and_bad_input(config: Config) -> None:
    def run() -> list[tuple[float, float]]:
        rng = np.random.default_rng(5)
        free, walled, pose = random_world(rng)
        planner = ExplorePlanner(
            config.planning.explore, config.limits, RADIUS, np.random.default_rng(3)
        )
        drive = Drive(planner, pose, make_free(free, 0.0, obstacle=walled))
        return [(o.command.v, o.command.w) for o in (drive.step() for _ in range(900))]

    assert run() == run()
    planner = ExplorePlanner(
        config.planning.explore, config.limits, RADIUS, np.random.default_rng(0)
    )
    with pytest.raises(ValueError, match="finite"):
        planner.update(math.inf, SE2(), None)
    assert planner.update(0.0, None, None).command.is_stop
    with pytest.raises(ValueError, match="body_radius"):
        ExplorePlanner(config.planning.explore, config.limits, 0.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="min_step"):
        ExplorePlanner(
            dataclasses.replace(config.planning.explore, min_step=5.0),
            config.limits,
            RADIUS,
            np.random.default_rng(0),
        )


def test_framed_grid_is_moved_into_the_planner_frame(config: Config) -> None:
    """A grid kept in the odometry frame, with the correction into the model frame."""
    from robot.planning.explore import FramedGrid

    shape = (60, 200)
    free = np.zeros(shape, dtype=bool)
    free[10:50, 0:200] = True
    wall = np.zeros(shape, dtype=bool)
    wall[9, :] = wall[50, :] = True
    # In the grid's frame the row of cells is at x = 3.0; the frame is 1 m behind.
    grid = FramedGrid(np.ones((40, 2), dtype=bool), (3.0, 0.5), 0.05, SE2(1.0, 0.0, 0.0))
    planner = no_scan_planner(config)
    drive = Drive(planner, SE2(1.0, 1.5, 0.0), make_free(free, 0.0, obstacle=wall))
    for _ in range(1500):
        drive.step(obstacles=[grid])
        assert drive.pose.x < 4.0 - RADIUS + 0.03


def test_looks_into_a_room_through_its_doorway(config: Config) -> None:
    """A corridor seen end to end and walled, with a 0.9 m doorway in one wall
    and an unseen room behind it: the doorway is a frontier worth going for
    (its value is the room's unknown area, not its width), looked at from a
    viewpoint in sight of it (not through the wall)."""
    shape = (140, 200)
    free = np.zeros(shape, dtype=bool)
    free[20:60, 2:198] = True  # corridor y 1..3, x 0.1..9.9
    wall = np.zeros(shape, dtype=bool)
    wall[19, :] = wall[60, :] = True
    wall[:, 1] = wall[:, 198] = True
    wall[60, 140:158] = False  # the doorway, x 7.0..7.9
    planner = no_scan_planner(config)
    drive = Drive(planner, SE2(1.5, 2.0, 0.0), make_free(free, 0.0, obstacle=wall))
    looked = False
    frontier_seen = False
    for _ in range(2400):
        out = drive.step()
        frontier_seen |= any(
            abs(f[0] - 7.45) < 0.6 and abs(f[1] - 3.0) < 0.6 for f in out.frontiers
        )
        # Stopped at a viewpoint, the doorway well inside the field of view.
        door_dir = math.atan2(3.0 - drive.pose.y, 7.45 - drive.pose.x)
        facing = abs(math.remainder(drive.pose.theta - door_dir, 2 * math.pi)) < math.radians(30)
        if facing and drive.pose.x > 3.5 and out.command.is_stop:
            looked = True
            break
    assert frontier_seen
    assert looked, f"never looked into the doorway: {drive.pose} ({out.status})"
    assert math.hypot(7.45 - drive.pose.x, 3.0 - drive.pose.y) <= 3.5


def test_moves_straight_along_a_ragged_corridor(config: Config) -> None:
    """The free space's edges are ragged (as a view's polygon is); the moves aim
    at the path far ahead, so the robot does not zig-zag down the corridor."""
    rng = np.random.default_rng(4)
    shape = (68, 340)
    seen = np.zeros(shape, dtype=bool)
    seen[10:58, 0:280] = True  # 2.4 m wide, seen 14 m down, unexplored beyond
    free = seen.copy()
    for j in range(0, 280, 10):  # bumps of up to 0.4 m on both sides
        free[10 : 10 + int(rng.integers(0, 9)), j : j + 10] = False
        free[58 - int(rng.integers(0, 9)) : 58, j : j + 10] = False
    wall = np.zeros(shape, dtype=bool)
    wall[9, :] = wall[58, :] = True
    wall[:, 0] = True
    planner = no_scan_planner(config)
    drive = Drive(planner, SE2(1.0, 1.7, 0.0), make_free(free, 0.0, obstacle=wall, seen=seen))
    turned = 0.0
    for _ in range(int(40 / drive.dt)):
        before = drive.pose.theta
        drive.step()
        turned += abs(math.remainder(drive.pose.theta - before, 2 * math.pi))
    assert drive.pose.x > 8.0, drive.pose
    assert turned < math.radians(30), math.degrees(turned)


def test_a_step_shorter_than_arriving_is_no_step(planner: ExplorePlanner) -> None:
    """A straight move that would end within ``arrive_distance`` makes no
    progress (the robot would arrive at once and plan again forever)."""
    mask = disc((80, 80), (2.0, 2.0), 1.5)
    free = make_free(mask, 0.0)
    clear = raster.clearance(mask, RES)
    here = np.array([2.0, 2.0])
    tiny = planner.cfg.arrive_distance * 0.5
    path = np.array([here, here + [tiny, 0.0]])
    assert planner._waypoint(path, free, clear, SE2(2.0, 2.0, 0.0)) is None
    far = np.array([here, here + [0.5, 0.0]])
    end = planner._waypoint(far, free, clear, SE2(2.0, 2.0, 0.0))
    assert end is not None and float(np.linalg.norm(end - here)) >= planner.cfg.arrive_distance


def doorway_scene(blocked_middle: bool = False) -> FreeSpace:
    """A corridor (y 1..3) and a room behind its wall (y 3.1..), seen through a
    0.9 m doorway (x 7.0..7.9). The free space marks the jambs low obstacles
    with a radius and keeps off them: its neck in the doorway is 0.65 m, too
    narrow for the 0.65 m robot with its margin."""
    shape = (140, 200)
    free = np.zeros(shape, dtype=bool)
    free[20:60, 2:198] = True  # corridor
    free[62:120, 128:170] = True  # the room, as far as it was seen (x 6.4..8.5)
    free[60:62, 140:158] = True  # the doorway
    seen = free.copy()
    solid = np.zeros(shape, dtype=bool)
    solid[19, :] = solid[:, 1] = solid[:, 198] = True
    solid[60:62, :140] = solid[60:62, 158:] = True  # the wall, 0.1 m thick
    for x in (7.0, 7.9):
        for y in (3.0, 3.1):
            solid |= disc(shape, (x, y), 0.125)  # the jambs' feet, inflated
    if blocked_middle:
        solid |= disc(shape, (7.45, 3.2), 0.1)  # a box standing in the doorway
    cells = np.zeros(shape, np.uint8)
    cells[free & ~solid] |= FREE
    cells[seen] |= SEEN
    cells[solid] |= LOW
    return FreeSpace(0.0, np.zeros((0, 2)), cells, (0.0, 0.0), RES, SE2(), 0.0)


# The door as the wall model finds it: its frame's outer edges, 6 cm beyond the jambs.
DOORWAY = np.array([[[6.94, 3.0], [7.96, 3.0]]])
# The same doorway as a gap between two wall segments: jamb to jamb, 0.9 m.
GAP = np.array([[[7.0, 3.0], [7.9, 3.0]]])


@pytest.mark.parametrize(
    ("doorways", "blocked", "enters"),
    [
        (None, False, False),
        (DOORWAY, False, True),
        (DOORWAY, True, False),
        (GAP, False, True),
        (GAP, True, False),
    ],
)
def test_passes_a_doorway_the_wall_model_found(
    config: Config, doorways: np.ndarray | None, blocked: bool, enters: bool
) -> None:
    """Through the free space's narrow neck only where the wall model found the
    door (its jambs known to a few cm) or a doorway-wide gap between its wall
    segments (jamb to jamb: 0.9 m, which ``doorway_jamb_clearance`` must
    leave wide enough), never nearer a jamb than the body radius, slowly
    (``doorway_speed``) while its body reaches into the passage, and not past
    a box standing in the doorway (the doorway set)."""
    planner = no_scan_planner(config, **DOORWAY_SET)
    drive = Drive(planner, SE2(6.0, 2.0, 0.0), doorway_scene(blocked))
    jambs = np.array([[x, y] for x in (7.0, 7.9) for y in (3.0, 3.1)])
    deepest = drive.pose.y
    cfg = planner.cfg
    for _ in range(2400):
        before = drive.pose
        out = drive.step(doorways=doorways)
        deepest = max(deepest, drive.pose.y)
        gap = np.linalg.norm(jambs - drive.pose.translation, axis=1).min()
        assert gap >= RADIUS, f"{gap:.3f} m from a jamb at {drive.pose}"
        reaches_in = abs(before.y - 3.0) < cfg.doorway_depth + RADIUS and 7.0 <= before.x <= 7.9
        if doorways is not None and reaches_in:
            # Slowly while the body reaches into the passage.
            assert out.command.v <= cfg.doorway_speed + 1e-9, (before, out.command)
        if deepest > 4.0:
            break
    assert (deepest > 4.0) == enters, f"deepest y {deepest:.2f}"


def _mark(fs: FreeSpace, mask: np.ndarray, flags: int) -> FreeSpace:
    cells = fs.cells.copy()
    cells[mask] = (cells[mask] & ~FREE) | flags
    return dataclasses.replace(fs, cells=cells)


@pytest.mark.parametrize(
    ("what", "enters"),
    [("stray match", True), ("ribbon", True), ("confirmed match", False)],
)
def test_a_doorway_passage_gives_way_only_to_what_is_not_confirmed(
    config: Config, what: str, enters: bool
) -> None:
    """In the doorway, a cell one view's match marked (OBSTACLE alone) and a
    closing ribbon across the opening (the plain wall beyond, seen from the
    room: OBSTACLE | RIBBON) do not shut the room; matches confirmed by a
    second view (CONFIRMED) do."""
    shape = doorway_scene().cells.shape
    if what == "ribbon":
        mask = np.zeros(shape, dtype=bool)
        mask[61, 140:158] = True
        fs = _mark(doorway_scene(), mask, OBSTACLE | RIBBON)
    else:
        mask = disc(shape, (7.3, 3.05), 0.05)
        assert mask.sum() >= 2
        flags = OBSTACLE | (CONFIRMED if what == "confirmed match" else 0)
        fs = _mark(doorway_scene(), mask, flags)
    planner = no_scan_planner(config, **DOORWAY_SET)
    drive = Drive(planner, SE2(6.0, 2.0, 0.0), fs)
    deepest = drive.pose.y
    for _ in range(2400):
        drive.step(doorways=GAP)
        deepest = max(deepest, drive.pose.y)
        if deepest > 4.0:
            break
    assert (deepest > 4.0) == enters, f"deepest y {deepest:.2f}"


def _jamb_marked_doorway() -> FreeSpace:
    """The doorway of :func:`doorway_scene` (x 7.0..7.9) with its jambs marked
    only by confirmed matches (5 cm discs, as the free space marks a match),
    the floor free up to them."""
    shape = (140, 200)
    free = np.zeros(shape, dtype=bool)
    free[20:60, 2:198] = True
    free[62:120, 128:170] = True
    free[60:62, 140:158] = True
    seen = free.copy()
    solid = np.zeros(shape, dtype=bool)
    solid[19, :] = solid[:, 1] = solid[:, 198] = True
    solid[60:62, :140] = solid[60:62, 158:] = True
    marks = np.zeros(shape, dtype=bool)
    for x in (7.0, 7.9):
        for y in (3.0, 3.1):
            marks |= disc(shape, (x, y), 0.05)
    cells = np.zeros(shape, np.uint8)
    cells[free & ~solid & ~marks] |= FREE
    cells[seen] |= SEEN
    cells[solid] |= LOW
    cells[marks] |= OBSTACLE | CONFIRMED
    return FreeSpace(0.0, np.zeros((0, 2)), cells, (0.0, 0.0), RES, SE2(), 0.0)


@pytest.mark.parametrize("too_wide", [0.0, 0.15])
def test_a_doorway_passage_keeps_clear_of_the_jambs_the_views_see(
    config: Config, too_wide: float
) -> None:
    """A door the wall model found too wide (its jamb 15 cm beyond the real
    one, or the pose drifted since it was found): the passage gives way to
    the marks at its sides, so without a check it would lead the body,
    approaching from the side, into the real jamb (a 26 cm gap to a 32.5 cm
    body, measured). The confirmed matches on the door's line mark the real
    jamb: the passage keeps its clearance from them, and the robot still
    gets in."""
    planner = no_scan_planner(config)
    drive = Drive(planner, SE2(8.5, 2.6, 0.0), _jamb_marked_doorway())
    jambs = np.array([[x, y] for x in (7.0, 7.9) for y in (3.0, 3.1)])
    door = np.array([[[6.94, 3.0], [7.96 + too_wide, 3.0]]])
    deepest = drive.pose.y
    for _ in range(2400):
        drive.step(doorways=door)
        deepest = max(deepest, drive.pose.y)
        gap = np.linalg.norm(jambs - drive.pose.translation, axis=1).min()
        assert gap >= RADIUS, f"{gap:.3f} m from a jamb at {drive.pose}"
        if deepest > 4.0:
            break
    assert deepest > 4.0, f"deepest y {deepest:.2f}"


def test_doorways_must_be_segments(planner: ExplorePlanner) -> None:
    fs = doorway_scene()
    with pytest.raises(ValueError, match="doorways must be"):
        planner.update(0.0, SE2(6.0, 2.0, 0.0), fs, doorways=np.zeros((2, 2)))


def test_looks_square_on_into_a_doorway_whose_room_is_unseen(config: Config) -> None:
    """A door the wall model found, its room not yet seen: the robot looks
    through it square-on (which shows the room across the door's width), not
    at a slant from wherever the doorway first came into view."""
    scene = doorway_scene()
    cells = scene.cells.copy()
    cells[62:, :] = 0  # nothing seen beyond the door's line
    cells[60:62, 140:158] &= ~FREE  # the doorway: seen, its free space kept off the jambs
    unseen = dataclasses.replace(scene, cells=cells)
    planner = no_scan_planner(config)
    drive = Drive(planner, SE2(2.0, 2.0, 0.0), unseen)
    view = np.array([7.45, 3.0 - config.planning.explore.door_view_distance])
    for _ in range(3000):
        out = drive.step(doorways=DOORWAY)
        at_view = np.linalg.norm(drive.pose.translation - view) < 0.25
        door = math.atan2(3.0 - drive.pose.y, 7.45 - drive.pose.x)
        facing = abs(math.remainder(drive.pose.theta - door, 2 * math.pi))
        if at_view and out.mode != "move" and facing < math.radians(5.0):
            break
    else:
        pytest.fail(f"never looked square-on into the doorway: {drive.pose} ({out.status})")


def room_behind_the_doorway() -> FreeSpace:
    """:func:`doorway_scene` with the room seen whole (walled all round) and the
    corridor's east end still unexplored: the only frontier lies out of the
    room, through the doorway's 0.65 m neck."""
    fs = doorway_scene()
    cells = fs.cells.copy()
    ring = np.zeros(cells.shape, dtype=bool)
    ring[61:121, 127] = ring[61:121, 170] = ring[120, 127:171] = True
    cells[ring] = (cells[ring] | LOW) & ~FREE
    cells[:, 198] &= ~LOW  # the corridor goes on east, unseen beyond x = 9.5
    cells[20:60, 190:] = 0
    return dataclasses.replace(fs, cells=cells)


@pytest.mark.parametrize(
    ("passable", "memory", "escape", "leaves"),
    [
        (True, 15.0, False, True),
        (False, 15.0, False, False),
        (True, 1.0, False, False),
        (False, 15.0, True, True),
        (False, 1.0, True, True),
    ],
)
def test_its_own_track_is_its_way_back_out(
    config: Config, passable: bool, memory: float, escape: bool, leaves: bool
) -> None:
    """The robot came into the room through the doorway (the wall model lost
    the door since): where its centre has been stays passable, so it leaves
    for the frontier outside; without that it is shut in, and so it is when
    the doorway lies farther back on its track than track_memory. With
    escape_track it is not: after a full turn with nothing reachable its
    track (escape_memory of it) is its way out."""
    cfg = dataclasses.replace(
        config.planning.explore,
        initial_scan_deg=0.0,
        passable_track=passable,
        track_memory=memory,
        escape_track=escape,
        escape_memory=15.0,
    )
    planner = ExplorePlanner(cfg, config.limits, RADIUS, np.random.default_rng(0))
    fs = room_behind_the_doorway()
    t = 0.0
    for y in np.arange(2.0, 5.0, 0.02):  # the way in, along the doorway's middle
        t += 0.05
        planner.update(t, SE2(7.45, float(y), math.pi / 2), dataclasses.replace(fs, t=t))
    drive = Drive(planner, SE2(7.45, 5.0, math.pi / 2), fs, t=t)
    jambs = np.array([[x, y] for x in (7.0, 7.9) for y in (3.0, 3.1)])
    lowest = drive.pose.y
    statuses = set()
    for _ in range(3000):
        out = drive.step()
        statuses.add(out.status)
        lowest = min(lowest, drive.pose.y)
        gap = np.linalg.norm(jambs - drive.pose.translation, axis=1).min()
        assert gap >= RADIUS, f"{gap:.3f} m from a jamb at {drive.pose}"
        if lowest < 2.5:
            break
    assert (lowest < 2.5) == leaves, f"lowest y {lowest:.2f}, {sorted(statuses)}"


def test_wall_gaps_are_the_doorway_wide_openings_along_a_spine() -> None:
    """Segments of one spine in any order and direction: the 0.9 m opening
    between two of them is a doorway, jamb to jamb; a 0.3 m crack and a 2 m
    junction are not; overlapping segments leave no gap; segments of different
    spines are never paired."""
    seg = np.array(
        [
            [[5.0, 0.0], [2.9, 0.0]],  # spine 0, reversed
            [[0.0, 0.0], [2.0, 0.0]],  # spine 0: 0.9 m to the one above
            [[5.3, 0.0], [6.0, 0.0]],  # spine 0: 0.3 m crack
            [[8.0, 0.0], [9.0, 0.0]],  # spine 0: 2.0 m junction
            [[8.5, 0.0], [9.5, 0.0]],  # spine 0: overlaps the previous one
            [[10.4, 0.0], [11.0, 0.0]],  # spine 0: 0.9 m after the overlap's end
            [[0.0, 3.0], [2.0, 3.0]],  # spine 1
            [[2.5, 2.0], [2.5, 1.0]],  # spine 2, alone
        ]
    )
    spine = np.array([0, 0, 0, 0, 0, 0, 1, 2])
    gaps = wall_gaps(seg[:, 0], seg[:, 1], spine, 0.6, 1.4)
    assert gaps.shape == (2, 2, 2)
    np.testing.assert_allclose(gaps[0], [[2.0, 0.0], [2.9, 0.0]])
    np.testing.assert_allclose(gaps[1], [[9.5, 0.0], [10.4, 0.0]])
    none = wall_gaps(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.intp), 0.6, 1.4)
    assert none.shape == (0, 2, 2)


def test_wall_gaps_follow_a_slanted_spine() -> None:
    """A spine at 30 degrees: the gap is measured along it."""
    u = np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    a0, a1 = 0.0 * u, 2.0 * u
    b0, b1 = 3.0 * u, 5.0 * u
    gaps = wall_gaps(np.stack([b0, a0]), np.stack([b1, a1]), np.array([4, 4]), 0.6, 1.4)
    np.testing.assert_allclose(gaps, [[2.0 * u, 3.0 * u]], atol=1e-12)


def _leaf_cells(shape: tuple[int, int], x: float, y0: float, y1: float, r: float) -> np.ndarray:
    """Cells within ``r`` of the segment x = ``x``, y0..y1."""
    yy, xx = (np.mgrid[0 : shape[0], 0 : shape[1]] + 0.5) * RES
    dy = np.clip(yy, y0, y1) - yy
    return np.hypot(xx - x, dy) <= r


LEAF = np.array([[[7.01, 3.1], [7.01, 4.0]]])  # the open leaf at the west jamb, into the room


def test_passage_box_runs_on_along_an_open_leaf(config: Config) -> None:
    """The default passage keeps the jamb clearance and the default depth; a
    leaf standing at a jamb stretches it to the leaf's free end on its side
    and narrows it where the leaf leans into the opening; a segment along the
    wall, away from the jambs or longer than the doorway is wide (a ribbon
    across the room from a jamb) changes nothing; a leaf leaning in far leaves
    a passage too narrow for the robot, a doorway no wider than the two jamb
    clearances none."""
    cfg = dataclasses.replace(config.planning.explore, **DOORWAY_SET)  # type: ignore[arg-type]
    jc, depth, zone = cfg.doorway_jamb_clearance, cfg.doorway_depth, cfg.doorway_jamb_zone
    a, b = np.array([7.0, 3.0]), np.array([7.9, 3.0])
    u, n, lo, hi, back, front = passage_box(a, b, np.zeros((0, 2, 2)), cfg)
    np.testing.assert_allclose(u, [1.0, 0.0])
    np.testing.assert_allclose(n, [0.0, 1.0])
    assert (lo, hi, back, front) == pytest.approx((jc, 0.9 - jc, depth, depth))
    _, _, lo, hi, back, front = passage_box(a, b, LEAF, cfg)
    assert front == pytest.approx(1.0 + zone) and back == pytest.approx(depth)
    assert lo == pytest.approx(0.01 + jc) and hi == pytest.approx(0.9 - jc)
    # At the east jamb, on the corridor side, leaning 3 degrees into the opening.
    lean = 0.8 * math.sin(math.radians(3.0))
    east = np.array([[[7.9, 3.0], [7.9 - lean, 3.0 - 0.8]]])
    _, _, lo, hi, back, front = passage_box(a, b, east, cfg)
    assert back == pytest.approx(0.8 + zone) and front == pytest.approx(depth)
    assert hi == pytest.approx(0.9 - lean - jc)
    others = np.array(
        [[[7.9, 3.0], [9.0, 3.0]], [[7.45, 3.5], [7.45, 4.5]], [[7.9, 3.05], [7.6, 6.5]]]
    )
    assert passage_box(a, b, others, cfg)[2:] == pytest.approx((jc, 0.9 - jc, depth, depth))
    steep = np.array([[[7.0, 3.0], [7.0 + 0.9 * math.sin(0.4), 3.0 + 0.9 * math.cos(0.4)]]])
    _, _, lo, hi, _, _ = passage_box(a, b, steep, cfg)
    assert lo == pytest.approx(0.9 * math.sin(0.4) + jc) and hi - lo < 2 * RADIUS
    assert passage_box(a, a + [jc, 0.0], np.zeros((0, 2, 2)), cfg) is None


@pytest.mark.parametrize("leaves", [True, False])
def test_leaves_a_room_past_the_open_leaf(config: Config, leaves: bool) -> None:
    """Inside the room, the door's leaf stands 0.9 m into it along the west
    jamb; the free space keeps its margins off the leaf's inflated marks and
    the east jamb's end is marked a little into the room, so beyond the
    passage's default depth its neck is too narrow. Given the leaf
    (a wall-model segment), the passage runs along it and the robot leaves for
    the frontier outside, never nearer the leaf or a jamb than its radius."""
    fs = room_behind_the_doorway()
    cells = fs.cells.copy()
    marks = _leaf_cells(cells.shape, 7.02, 3.1, 4.0, 0.02 + 0.075)
    cells[marks] |= LOW
    cells[_leaf_cells(cells.shape, 7.02, 3.1, 4.0, 0.02 + 0.075 + 0.06)] &= ~FREE
    # The east jamb's end seen from the room, smeared by the pose's error.
    smear = _leaf_cells(cells.shape, 7.92, 3.1, 3.6, 0.06)
    cells[smear] = (cells[smear] | OBSTACLE | CONFIRMED) & ~FREE
    fs = dataclasses.replace(fs, cells=cells)
    planner = no_scan_planner(config, **{**DOORWAY_SET, "doorway_track": False})
    drive = Drive(planner, SE2(7.7, 4.8, -math.pi / 2), fs)
    lowest = drive.pose.y
    for _ in range(3000):
        drive.step(doorways=GAP, leaves=LEAF if leaves else None)
        lowest = min(lowest, drive.pose.y)
        p = drive.pose.translation
        leaf_gap = math.hypot(p[0] - 7.04, max(0.0, p[1] - 4.0, 3.1 - p[1]))
        jamb_gap = min(math.hypot(p[0] - x, p[1] - y) for x in (7.0, 7.9) for y in (3.0, 3.1))
        assert min(leaf_gap, jamb_gap) >= RADIUS, f"too near at {drive.pose}"
        if lowest < 2.5:
            break
    assert (lowest < 2.5) == leaves, f"lowest y {lowest:.2f}"


@pytest.mark.parametrize(
    ("doorway_track", "escape", "mark", "leaves"),
    [
        (True, False, 0, True),
        (False, False, 0, False),
        (True, False, OBSTACLE | CONFIRMED, False),
        (True, False, LOW, False),
        (False, True, 0, True),
        (False, True, OBSTACLE | CONFIRMED, False),
        (False, True, OBSTACLE, False),
        (False, True, OBSTACLE | RIBBON, True),
        (False, True, LOW, True),
    ],
)
def test_its_track_through_a_doorway_is_its_way_out(
    config: Config, doorway_track: bool, escape: bool, mark: int, leaves: bool
) -> None:
    """The robot came into the room through the doorway the wall model found;
    the free space just inside has shrunk since (nothing is free within 1 m
    of the door, only seen). Its track through the doorway stays passable
    (``doorway_track``; with ``escape_track`` all of it once a full turn found
    nothing reachable), so it leaves for the frontier outside; without that
    it is shut in, and so it is when a confirmed match has been seen on its
    track in the doorway since (someone standing there; an escape stops at
    any match there, confirmed or not). A low mark there (the floor band's:
    it drove over that floor) shuts the doorway track but not an escape, nor
    does a closing ribbon (no match: the plain wall beyond)."""
    cfg = dataclasses.replace(
        config.planning.explore,
        **{  # type: ignore[arg-type]
            **DOORWAY_SET,
            "initial_scan_deg": 0.0,
            "doorway_track": doorway_track,
            "escape_track": escape,
        },
    )
    assert not cfg.passable_track
    planner = ExplorePlanner(cfg, config.limits, RADIUS, np.random.default_rng(0))
    fs = room_behind_the_doorway()
    cells = fs.cells.copy()
    cells[62:82, 128:170] &= ~FREE  # y 3.1..4.1: seen, no longer free
    if mark:
        spot = disc(cells.shape, (7.45, 3.6), 0.1)
        cells[spot] = (cells[spot] | mark) & ~FREE
    fs = dataclasses.replace(fs, cells=cells)
    t = 0.0
    for y in np.arange(2.0, 5.0, 0.02):  # the way in, along the doorway's middle
        t += 0.05
        planner.update(
            t, SE2(7.45, float(y), math.pi / 2), dataclasses.replace(fs, t=t), doorways=GAP
        )
    drive = Drive(planner, SE2(7.45, 5.0, math.pi / 2), fs, t=t)
    jambs = np.array([[x, y] for x in (7.0, 7.9) for y in (3.0, 3.1)])
    lowest = drive.pose.y
    for _ in range(3000):
        drive.step(doorways=GAP)
        lowest = min(lowest, drive.pose.y)
        gap = np.linalg.norm(jambs - drive.pose.translation, axis=1).min()
        assert gap >= RADIUS, f"{gap:.3f} m from a jamb at {drive.pose}"
        if lowest < 2.9:
            break
    # Out of the room: its centre past the wall's corridor face (y 3.0).
    assert (lowest < 2.9) == leaves, f"lowest y {lowest:.2f}"


@pytest.mark.parametrize("start_x", [6.5, 7.0, 8.0])
def test_no_turn_and_move_dither_before_a_doorway(config: Config, start_x: float) -> None:
    """When a move's bow off the straight line does not fit after a turn to the
    heading tolerance, the next turn ends closer (a quarter of it), instead of
    turning to the same tolerance and failing the same check again on every new
    view (turn, move, turn ...: 6-7 switches here before, 3-4 now)."""
    planner = no_scan_planner(config, **DOORWAY_SET)
    drive = Drive(planner, SE2(start_x, 2.0, 0.0), doorway_scene())
    switches, last = 0, ""
    for _ in range(2400):
        mode = drive.step(doorways=DOORWAY).mode
        if {last, mode} == {"turn", "move"}:
            switches += 1
        last = mode
        if drive.pose.y > 4.0:
            break
    assert drive.pose.y > 4.0, drive.pose
    assert switches <= 4, switches


@pytest.mark.parametrize(("far", "goes"), [(0.0, False), (5.0, True)])
def test_looks_from_farther_when_no_frontier_is_in_sight_near_enough(
    config: Config, far: float, goes: bool
) -> None:
    """A room (x 0.5..3 m) whose only way on is a 0.4 m strip of seen floor,
    too narrow for the robot, ending in the unknown 4 m further: no reachable
    cell lies within ``look_distance`` of that frontier, so only
    ``far_look_distance`` gives a target (to look again at the strip from the
    room: a stray mark may be what narrowed it)."""
    shape = (60, 200)
    free = np.zeros(shape, dtype=bool)
    free[10:50, 10:60] = True  # the room
    free[26:34, 60:140] = True  # the strip, seen free to x = 7 m
    seen = free.copy()
    seen[6:54, 6:140] = True  # the walls around it were seen too
    solid = seen & ~free
    planner = no_scan_planner(config, far_look_distance=far)
    drive = Drive(planner, SE2(1.5, 1.5, 0.0), make_free(free, 0.0, obstacle=solid, seen=seen))
    goals = []
    for _ in range(200):
        out = drive.step()
        if out.goal is not None:
            goals.append(out.goal)
    assert bool(goals) == goes, out.status
    for g in goals:
        assert g[0] <= 3.0  # from the room, looking down the strip


def test_a_target_given_up_for_stopped_moves_is_tried_once_more_from_afar(config: Config) -> None:
    """Moves towards the corridor's end stopped again and again: the target is
    given up, and tried once more only after the robot has gone
    ``retry_distance`` from where it gave up (what stopped them is often where
    it stood)."""
    shape = (40, 200)
    free = np.zeros(shape, dtype=bool)
    free[10:30, 2:120] = True  # a corridor 1 m wide to x = 6 m, unseen beyond
    wall = np.zeros(shape, dtype=bool)
    wall[9, :] = wall[30, :] = True
    wall[:, 1] = True
    fs = make_free(free, 0.0, obstacle=wall, seen=free | wall)
    planner = no_scan_planner(config, retry_distance=2.0)  # off by default (README, stop 17)
    cfg = planner.cfg
    st = planner._state
    here = SE2(1.0, 1.0, 0.0)
    st.blocked = cfg.max_retries  # stopped that often on the way
    planner._plans = 0
    planner._replan(0.0, here, fs, [])
    assert len(st.given_up) == 1 and len(st.blocked_at) == 1
    look = st.given_up[0][0]
    assert look[0] > 5.0
    # Nearby it stays given up (the corridor's end is the only frontier).
    assert planner._plan(SE2(1.0 + 0.5 * cfg.retry_distance, 1.0, 0.0), fs, [])[0] is None
    afar = SE2(1.0 + cfg.retry_distance + 0.1, 1.0, 0.0)
    plan, _ = planner._plan(afar, fs, [])
    assert plan is not None and np.linalg.norm(plan.look - look) < cfg.visited_radius
    assert not st.blocked_at and len(st.retried) == 1 and not st.given_up
    # Given up a second time, it stays given up wherever the robot goes.
    st.blocked = cfg.max_retries
    planner._plans = 0
    planner._replan(1.0, afar, fs, [])
    assert len(st.given_up) == 1 and not st.blocked_at
    assert planner._plan(SE2(1.0, 1.0, 0.0), fs, [])[0] is None
    # Off (0): given up for good the first time.
    off = no_scan_planner(config, retry_distance=0.0)
    off._state.blocked = cfg.max_retries
    off._plans = 0
    off._replan(0.0, here, fs, [])
    assert len(off._state.given_up) == 1 and not off._state.blocked_at


def test_every_first_step_blocked_ends_the_exploration(config: Config) -> None:
    """A target whose first step never fits keeps the robot turning to look
    again ("the next step would leave free space"), but not for ever: after
    two full turns with no move it counts as nowhere to go, and the
    exploration ends after the turns that follow."""
    shape = (100, 100)
    free = np.zeros(shape, dtype=bool)
    free[10:90, 10:90] = True
    planner = no_scan_planner(config)
    planner._plan = lambda *_: (None, "blocked")  # type: ignore[method-assign]
    drive = Drive(planner, SE2(2.5, 2.5, 0.0), make_free(free, 0.0))
    turn_s = 2.0 * math.pi / math.radians(config.limits.max_turn_rate_deg)
    out = drive.step()
    for _ in range(int(6 * turn_s / drive.dt)):
        out = drive.step()
        assert out.command.v == 0.0
        if out.done:
            break
    assert out.done, out.status
    assert planner._state.unplanned_rotation >= 4.0 * math.pi
