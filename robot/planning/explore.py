"""Exploration planner: Mobi's strategy plus frontiers (Triendl and Kriegman 1987).

Mobi's strategy: generate enough free space to allow motion, move into the
middle of free space and look towards the middle of the free space ahead;
smaller steps near obstacles; a random choice when free space bifurcates;
rotate in place when there is no free space or nothing to look at (as Mobi
did in front of a blank wall); never a move that leaves free space. What
Mobi lacked, added here: prefer directions that lead to unexplored parts of
the building, and stop when nothing new is reachable.

Each plan (:meth:`ExplorePlanner.update` in mode ``plan``):

1. Clearance: the merged free space (plus the passages through the doors
   the wall model found and the doorway-wide gaps between its wall segments
   (:func:`wall_gaps`), minus cells an obstacle grid marks occupied and
   places the robot bumped into) gives each cell its distance to the nearest
   non-free cell; the robot's centre may go where that distance reaches its
   radius plus ``margin``. A doorway passage spans the door between its
   jambs, where the free space's own margins around the jambs would
   otherwise close a 90 cm doorway to a 65 cm robot (see
   :meth:`ExplorePlanner._passages`). Where the robot's centre has been
   (its track, ``passable_track``) counts as clear enough for its centre
   unless a bump or an obstacle grid blocks it: marks a later view puts
   there (a jamb's inflated foot or an open door's leaf seen from inside
   the room) would otherwise shut it into the room it came into.
2. Frontiers: cells seen free next to cells neither seen nor solid (the edge
   of what the views covered: the ends of the field of view, gaps between
   ribbons that look different in both images, open doorways). A cluster's
   value is the unknown area within ``gain_radius`` of it (a doorway is worth
   the room behind it); clusters worth less than ``min_frontier`` are
   ignored, as are frontiers already looked at. The wall model's walls and
   closed doors are solid here, except where the merged free space lies
   across them (views have seen through there).
3. Shortest paths from the robot (Dijkstra on a ``plan_resolution`` grid)
   cost distance times a penalty for low clearance, so paths keep to the
   middle of free space. A frontier cluster's target is its cheapest cell
   from which the cluster lies between ``min_look_distance`` and
   ``look_distance`` and in sight (the straight line to it crosses only
   cells seen free: a room is looked at through its doorway, not through
   its wall), or when no cluster has one, up to ``far_look_distance`` (a
   view from farther re-sees the floor between, where a stray mark may
   have narrowed the way); its utility is its value over the time to get there
   (driving at the speed limit, turning at the turn-rate limit, turns
   weighted by ``turn_cost_factor``: rotation is slow). Among targets within
   ``choice_tolerance`` of the best, when they lie in directions more than
   ``bifurcation_deg`` apart (free space that bifurcates), one branch is
   picked at random (seeded).
4. The move: a step (``step_gain`` times the clearance at the robot,
   between ``min_step`` and ``max_step``: smaller steps near obstacles)
   towards the farthest path point within ``carrot_distance`` that the swept
   footprint reaches straight inside free space (string pulling: no zig-zag
   along the path's wiggles; failing that, the farthest path point within
   the step), checked before the move and again on every new free space
   during it (stop and replan when it fails). A target whose first step
   fails is skipped while the robot stays where it is.

At the target (or when it is within ``min_step``: no turn to reach it) the
robot turns until the frontier lies well inside its field of view
(``look_inside_deg``). A viewpoint is not used twice; a frontier
looked at from two viewpoints and still there (the camera cannot resolve it)
is given up. With no reachable frontier the robot rotates on the spot
(``scan_step_deg`` at a time, replanning in between); after a full turn
without one, the given-up frontiers and used viewpoints are tried again
(``extra_rounds`` times: the free space has grown since); then, with
``escape_track``, its own track counts as passable (the way it came into a
room is the way out, when marks put there since narrowed the doorway; so
too at once when it has no room to move where it stands) until it has
looked at a target; when even that finds none it stops: the task is done.
A target whose first step does not fit keeps it turning to look again
(not idle), but only for two full turns without a move: then that counts
as no reachable frontier too.
A bump stops the robot; the spot is remembered as an obstacle and the robot
backs off before it replans.

Poses and grids are in the model frame of the free space (the corrected
odometry frame of the wall model); angles in radians, lengths in metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.config import ExploreConfig, LimitsConfig
from robot.core.errors import check_stage_time
from robot.core.geometry import SE2, wrap_angle
from robot.core.messages import VelocityCommand
from robot.mapping.free_space import CONFIRMED, LOW, OBSTACLE, RIBBON, SEEN, FreeSpace
from robot.planning import raster


class OccupiedCells(Protocol):
    """An obstacle grid the planner must respect (e.g. the occupancy grid).

    ``occupied[i, j]`` is the cell whose lower-left corner is at ``origin +
    (j, i) * resolution`` in the grid's own axis-aligned frame. A grid kept in
    another frame than the planner's (the raw odometry) may carry
    ``to_frame``: an SE2 from its frame to the planner's (see
    :class:`FramedGrid`); without it the frames are the same.
    """

    @property
    def occupied(self) -> NDArray[np.bool_]: ...

    @property
    def origin(self) -> tuple[float, float]: ...

    @property
    def resolution(self) -> float: ...


@dataclass(frozen=True)
class FramedGrid:
    """An obstacle grid in another frame, with the transform into the planner's."""

    occupied: NDArray[np.bool_]
    """(H, W) occupied cells, row i along +y of the grid's frame."""
    origin: tuple[float, float]
    """Lower-left corner of cell (0, 0) in the grid's frame, m."""
    resolution: float
    """Cell size, m."""
    to_frame: SE2
    """Grid frame -> planner frame (e.g. the wall model's correction for a grid
    kept in the odometry frame)."""


@dataclass(frozen=True)
class ExploreStep:
    """The planner's output for one tick."""

    command: VelocityCommand
    """Requested body velocity."""
    mode: str
    """'settle', 'scan', 'plan', 'turn', 'move', 'look', 'backoff' or 'done'."""
    status: str
    """One line for the status panel."""
    done: bool
    """Nothing new is reachable: exploration has finished."""
    goal: NDArray[np.float64] | None
    """Current target (2,), model frame, m (None when there is none)."""
    waypoint: NDArray[np.float64] | None
    """End of the current move (2,), model frame, m."""
    path: NDArray[np.float64]
    """Planned path to the goal (K, 2), model frame, m."""
    frontiers: NDArray[np.float64]
    """Centres of the frontier clusters of the last plan (F, 2), model frame, m."""


@dataclass(frozen=True)
class _Plan:
    goal: NDArray[np.float64]
    waypoint: NDArray[np.float64]
    path: NDArray[np.float64]
    look: NDArray[np.float64]
    """Point to look at from the goal."""
    square: bool = False
    """Look straight at ``look`` (a doorway), not just well inside the view."""


@dataclass
class _State:
    mode: str = "settle"
    t0: float | None = None
    rotated: float = 0.0
    """Rotation done in the current scan, rad."""
    scan_goal: float = 0.0
    """Rotation the current scan does, rad."""
    idle_rotation: float = 0.0
    """Rotation done since the last plan that found a target, rad."""
    unplanned_rotation: float = 0.0
    """Rotation done since the last accepted plan, blocked first steps or not, rad."""
    last_theta: float | None = None
    target_heading: float = 0.0
    fine_heading: bool = False
    """The turn must end within a quarter of ``heading_tolerance_deg``: a move's
    bow off the straight line did not fit after a turn to the full tolerance."""
    plan: _Plan | None = None
    goal_since: float = 0.0
    move_since: float = 0.0
    checked_t: float = -math.inf
    backoff_from: NDArray[np.float64] | None = None
    bumps: list[NDArray[np.float64]] = field(default_factory=list)
    given_up: list[tuple[NDArray[np.float64], float]] = field(default_factory=list)
    looked: list[NDArray[np.float64]] = field(default_factory=list)
    """Frontier points looked at."""
    viewpoints: list[NDArray[np.float64]] = field(default_factory=list)
    """Goals the robot looked from (not used again)."""
    frontiers: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    status: str = ""
    bumped: bool = False
    blocked: int = 0
    """Moves towards the current goal stopped by the free-space check."""
    skipped: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = field(default_factory=list)
    """Look points whose path was too tight from where the robot was (point, where)."""
    blocked_at: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = field(default_factory=list)
    """Look points given up for moves stopped again and again, and where the
    robot was (point, where): tried once more from ``retry_distance`` away."""
    retried: list[NDArray[np.float64]] = field(default_factory=list)
    """Look points tried once more already."""
    rounds: int = 0
    """Times the given-up targets were tried again."""
    track: list[NDArray[np.float64]] = field(default_factory=list)
    """Where the robot's centre has been (model frame), one point per cell of
    travel: it fitted there, so it stays passable (the way back out)."""
    track_at: list[float] = field(default_factory=list)
    """Distance travelled when each track point was recorded, m."""
    escaping: bool = False
    """No frontier was reachable after a full turn (or no room to move where
    it stands): its track is the way out until it has looked at a target
    (``escape_track``)."""


class ExplorePlanner:
    """Explores the building (stateful stage; see the module docstring).

    ``update(t, pose, free, obstacles, bumped, ready)`` once per control
    tick: ``pose`` is the robot's pose in the free space's frame, ``free``
    the newest merged free space (None before the first), ``obstacles``
    further grids to respect, ``bumped`` the bumper state and ``ready``
    whether the wall model has fixed its reference (the robot waits for it
    at the start, at most ``settle_timeout``).
    """

    def __init__(
        self,
        cfg: ExploreConfig,
        limits: LimitsConfig,
        body_radius: float,
        rng: np.random.Generator,
        mark_radius: float = 0.05,
    ) -> None:
        if not body_radius > 0:
            raise ValueError(f"ExplorePlanner: body_radius must be > 0, got {body_radius}")
        if not mark_radius >= 0:
            raise ValueError(f"ExplorePlanner: mark_radius must be >= 0, got {mark_radius}")
        if cfg.min_step > cfg.max_step:
            raise ValueError(
                "ExplorePlanner: planning.explore.min_step must not exceed max_step, got "
                f"{cfg.min_step} > {cfg.max_step}"
            )
        if cfg.min_look_distance >= cfg.look_distance:
            raise ValueError(
                "ExplorePlanner: planning.explore.min_look_distance must be below "
                f"look_distance, got {cfg.min_look_distance} >= {cfg.look_distance}"
            )
        self.cfg = cfg
        self.radius = float(body_radius)
        self.mark_radius = float(mark_radius)
        """How far the free space's mark of a match reaches past the edge it
        marks, m (``mapping.free_space.carve_radius``)."""
        self.v_max = float(limits.max_speed)
        self.w_max = math.radians(limits.max_turn_rate_deg)
        self.a_max = float(limits.max_accel)
        self._rng = rng
        self._state = _State()
        self._closed = np.zeros((0, 2, 2))
        self._doorways = np.zeros((0, 2, 2))
        self._leaves = np.zeros((0, 2, 2))
        self._boxes: list[_Box | None] = []
        self._segments_in: tuple[object, object, object] = (None, None, None)

    def reset(self) -> None:
        """Start over (a new exploration)."""
        self._state = _State()

    # ------------------------------------------------------------------ public

    def update(
        self,
        t: float,
        pose: SE2 | None,
        free: FreeSpace | None,
        obstacles: Sequence[OccupiedCells] = (),
        bumped: bool = False,
        ready: bool = True,
        closed: NDArray[np.float64] | None = None,
        doorways: NDArray[np.float64] | None = None,
        leaves: NDArray[np.float64] | None = None,
    ) -> ExploreStep:
        """The velocity to request now, and what the planner is doing.

        ``closed`` (K, 2, 2): segments known to be solid (the wall model's
        walls and closed doors); no frontier lies across them. ``doorways``
        (D, 2, 2): jamb-to-jamb segments of doors that may be open (see
        :meth:`_passages`). ``leaves`` (L, 2, 2): segments that may be an
        open door's leaf standing at a jamb (the wall model's other segments):
        they bound a doorway's passage beyond its line (:func:`passage_box`).
        The same array objects as in the last call are taken as unchanged
        (the task passes one wall model's arrays until the next view).
        """
        check_stage_time("ExplorePlanner.update", t)
        st = self._state
        given = (closed, doorways, leaves)
        if any(a is not b for a, b in zip(given, self._segments_in, strict=True)):
            # Once per new wall model (the control ticks between two views
            # pass the same arrays): every clearance computed until then
            # reads them.
            self._closed = _segments("closed", closed)
            self._doorways = _segments("doorways", doorways)
            self._leaves = _segments("leaves", leaves)
            self._boxes = [passage_box(a, b, self._leaves, self.cfg) for a, b in self._doorways]
            self._segments_in = given
        self._plans = 0
        if st.t0 is None:
            st.t0 = t
        if pose is None or free is None:
            return self._step(VelocityCommand.stop(), "waiting for the first free space")
        self._track_rotation(pose)
        self._record_track(pose, free.resolution)
        if bumped and not st.bumped and st.mode != "done":
            self._on_bump(pose)
        st.bumped = bumped
        mode = st.mode
        if mode == "done":
            return self._step(VelocityCommand.stop(), st.status or "exploration done", done=True)
        if mode == "settle":
            waited = t - st.t0
            if waited < self.cfg.settle_time or (not ready and waited < self.cfg.settle_timeout):
                return self._step(VelocityCommand.stop(), "waiting for the wall model")
            self._start_scan(math.radians(self.cfg.initial_scan_deg), "looking around")
        if st.mode == "backoff":
            return self._backoff(pose, free)
        if st.mode == "scan":
            return self._scan(t, pose, free, obstacles)
        if st.mode == "plan":
            return self._replan(t, pose, free, obstacles)
        if st.mode in ("turn", "look"):
            return self._turn(t, pose, free, obstacles)
        return self._move(t, pose, free, obstacles)

    # ------------------------------------------------------------------ modes

    def _step(self, cmd: VelocityCommand, status: str, done: bool = False) -> ExploreStep:
        st = self._state
        plan = st.plan
        return ExploreStep(
            command=cmd,
            mode=st.mode,
            status=status,
            done=done,
            goal=None if plan is None else plan.goal,
            waypoint=None if plan is None else plan.waypoint,
            path=np.zeros((0, 2)) if plan is None else plan.path,
            frontiers=st.frontiers,
        )

    def _track_rotation(self, pose: SE2) -> None:
        st = self._state
        if st.last_theta is not None:
            d = abs(wrap_angle(pose.theta - st.last_theta))
            st.rotated += d
            st.idle_rotation += d
            st.unplanned_rotation += d
        st.last_theta = pose.theta

    def _record_track(self, pose: SE2, spacing: float) -> None:
        st = self._state
        cfg = self.cfg
        memory = max(
            cfg.track_memory if cfg.passable_track or cfg.doorway_track else 0.0,
            cfg.escape_memory if cfg.escape_track else 0.0,
        )
        if memory <= 0.0:
            return
        here = pose.translation
        if not st.track:
            st.track.append(here.copy())
            st.track_at.append(0.0)
            return
        step = float(np.linalg.norm(here - st.track[-1]))
        if step >= spacing:
            st.track.append(here.copy())
            st.track_at.append(st.track_at[-1] + step)
            # Older points lie farther off by the pose's drift: forget them.
            keep = st.track_at[-1] - memory
            while st.track_at[0] < keep:
                st.track.pop(0)
                st.track_at.pop(0)

    def _start_scan(self, angle: float, status: str) -> None:
        st = self._state
        if status == "looking around":
            st.idle_rotation = -angle  # the first look around does not count as idle
        st.mode = "scan"
        st.rotated = 0.0
        st.scan_goal = angle
        st.status = status

    def _rotate(self, error: float) -> VelocityCommand:
        w = max(-self.w_max, min(self.w_max, self.cfg.turn_gain * error))
        if abs(w) < self.cfg.min_turn_rate_frac * self.w_max:
            w = math.copysign(self.cfg.min_turn_rate_frac * self.w_max, error)
        return VelocityCommand(0.0, w)

    def _scan(
        self, t: float, pose: SE2, free: FreeSpace, obstacles: Sequence[OccupiedCells]
    ) -> ExploreStep:
        st = self._state
        if st.rotated >= st.scan_goal:
            st.mode = "plan"
            return self._replan(t, pose, free, obstacles)
        return self._step(VelocityCommand(0.0, self.w_max), st.status)

    def _replan(
        self,
        t: float,
        pose: SE2,
        free: FreeSpace,
        obstacles: Sequence[OccupiedCells],
        chain: bool = True,
    ) -> ExploreStep:
        st = self._state
        cfg = self.cfg
        self._plans += 1
        if self._plans > 2:
            # Planned twice this tick already (an arrival right at the start of
            # a move): wait for the next tick.
            return self._step(VelocityCommand.stop(), st.status)
        plan, reason = self._plan(pose, free, obstacles)
        for _ in range(self.cfg.max_retries):
            if reason != "blocked":
                break
            plan, reason = self._plan(pose, free, obstacles)
        if reason == "blocked":
            reason = "the next step would leave free space"
            if st.unplanned_rotation < 4.0 * math.pi:
                st.idle_rotation = 0.0  # there is somewhere to go: not done
            # Two full turns and every first step still blocked: there is
            # nowhere to go after all (the idle turn runs on to the end).
        if plan is None:
            st.plan = None
            if st.idle_rotation >= 2.0 * math.pi - 1e-6 and st.rounds < cfg.extra_rounds:
                # Nothing left but what was given up or looked from: the free
                # space has grown since, so try all of it once more.
                st.rounds += 1
                st.given_up.clear()
                st.looked.clear()
                st.viewpoints.clear()
                st.skipped.clear()
                st.idle_rotation = 0.0
                plan, reason = self._plan(pose, free, obstacles)
        stuck = reason == "no free space to move into"
        if (
            plan is None
            and (st.idle_rotation >= 2.0 * math.pi - 1e-6 or stuck)
            and self._can_escape()
        ):
            # Shut in (marks put after it came through narrowed the way) or
            # where the free space leaves it no room (a doorway): the way it
            # came in is the way out. What was given up from in here (blocked
            # on the way) may be reachable along it.
            st.escaping = True
            st.given_up.clear()
            st.skipped.clear()
            plan, reason = self._plan(pose, free, obstacles)
        if plan is None:
            st.plan = None
            if st.idle_rotation >= 2.0 * math.pi - 1e-6:
                st.escaping = False
                st.mode = "done"
                st.status = f"exploration done: {reason} after a full turn"
                return self._step(VelocityCommand.stop(), st.status, done=True)
            self._start_scan(math.radians(cfg.scan_step_deg), f"rotating: {reason}")
            return self._step(VelocityCommand(0.0, self.w_max), st.status)
        st.idle_rotation = 0.0
        st.unplanned_rotation = 0.0
        if st.plan is None or np.linalg.norm(st.plan.goal - plan.goal) > cfg.look_distance:
            st.goal_since = t
        if st.blocked >= cfg.max_retries:
            # Stopped again and again on the way: look for another target.
            look = plan.look.copy()
            st.given_up.append((look, cfg.visited_radius))
            st.blocked = 0
            if cfg.retry_distance > 0.0 and not any(
                np.linalg.norm(p - look) <= cfg.visited_radius for p in st.retried
            ):
                st.blocked_at.append((look, pose.translation.copy()))
        st.plan = plan
        st.move_since = t
        st.checked_t = free.t
        st.fine_heading = False
        heading = math.atan2(plan.waypoint[1] - pose.y, plan.waypoint[0] - pose.x)
        near_goal = np.linalg.norm(plan.goal - pose.translation) <= cfg.min_step
        if near_goal or np.linalg.norm(plan.waypoint - pose.translation) < cfg.arrive_distance:
            # A goal within a short step (the planner costs no turn towards it)
            # is looked from here: no turn about to reach it.
            return self._arrive(t, pose, free, obstacles)
        if abs(wrap_angle(heading - pose.theta)) > math.radians(cfg.drive_heading_deg):
            st.mode = "turn"
            st.target_heading = heading
            st.status = "turning towards the free space ahead"
            return self._turn(t, pose, free, obstacles)
        st.mode = "move"
        st.status = (
            "shut in: leaving along its own track"
            if st.escaping
            else "moving into the middle of free space"
        )
        return self._move(t, pose, free, obstacles, chain=chain)

    def _turn(
        self, t: float, pose: SE2, free: FreeSpace, obstacles: Sequence[OccupiedCells]
    ) -> ExploreStep:
        st = self._state
        err = wrap_angle(st.target_heading - pose.theta)
        tolerance = math.radians(self.cfg.heading_tolerance_deg)
        if st.fine_heading:
            tolerance *= 0.25
        if abs(err) <= tolerance:
            st.fine_heading = False
            if st.mode == "look":
                self._looked()
                st.mode = "plan"
                return self._replan(t, pose, free, obstacles)
            st.mode = "move"
            st.move_since = t
            return self._move(t, pose, free, obstacles)
        return self._step(self._rotate(err), st.status)

    def _move(
        self,
        t: float,
        pose: SE2,
        free: FreeSpace,
        obstacles: Sequence[OccupiedCells],
        chain: bool = True,
    ) -> ExploreStep:
        st = self._state
        cfg = self.cfg
        plan = st.plan
        if plan is None:
            st.mode = "plan"
            return self._replan(t, pose, free, obstacles)
        here = pose.translation
        to_wp = plan.waypoint - here
        dist = float(np.linalg.norm(to_wp))
        if dist < cfg.arrive_distance:
            return self._arrive(t, pose, free, obstacles)
        if t - st.goal_since > cfg.give_up_time:
            st.given_up.append((plan.look, cfg.look_distance))
            st.plan = None
            st.mode = "plan"
            return self._step(VelocityCommand.stop(), "giving up on an unreachable target")
        if dist < cfg.lookahead and not np.array_equal(plan.waypoint, plan.goal) and chain:
            # Plan the next move before this one ends (no stop in between).
            st.mode = "plan"
            return self._replan(t, pose, free, obstacles, chain=False)
        # Check the rest of the move on every new free space.
        heading = math.atan2(to_wp[1], to_wp[0])
        err = wrap_angle(heading - pose.theta)
        if free.t != st.checked_t:
            st.checked_t = free.t
            if not self._move_clear(pose, free, obstacles, plan.waypoint):
                st.mode = "plan"
                st.plan = None
                st.blocked += 1
                return self._step(
                    VelocityCommand.stop(), "stopped: the move would leave free space"
                )
            # Turning while driving bows the path out by about a quarter of
            # the distance times the heading error: turn on the spot first
            # when that would leave free space.
            bow = 0.25 * dist * abs(err)
            if bow > 0.01 and not self._move_clear(pose, free, obstacles, plan.waypoint, bow):
                st.mode = "turn"
                st.target_heading = heading
                # Already within the turn's tolerance: another turn to it would
                # end here again (turn, move, turn ... on every new view).
                st.fine_heading = abs(err) <= math.radians(cfg.heading_tolerance_deg)
                return self._step(VelocityCommand.stop(), "turning towards the free space ahead")
        if abs(err) > math.radians(cfg.drive_heading_deg):
            st.mode = "turn"
            st.target_heading = heading
            return self._step(VelocityCommand.stop(), "turning towards the free space ahead")
        v = min(self.v_max, 0.9 * math.sqrt(2.0 * self.a_max * dist))
        if cfg.doorway_speed < self.v_max and (st.escaping or self._in_doorway(here)):
            v = min(v, cfg.doorway_speed)  # centimetres a side: more views per cm
        v *= max(0.0, math.cos(min(0.5 * math.pi, 2.0 * abs(err))))
        w = max(-self.w_max, min(self.w_max, cfg.turn_gain * err))
        return self._step(VelocityCommand(v, w), st.status)

    def _arrive(
        self, t: float, pose: SE2, free: FreeSpace, obstacles: Sequence[OccupiedCells]
    ) -> ExploreStep:
        st = self._state
        plan = st.plan
        assert plan is not None
        if np.linalg.norm(plan.goal - pose.translation) <= max(
            self.cfg.lookahead, self.cfg.min_step
        ):
            # Turn only until the frontier is well inside the field of view
            # (straight at a doorway).
            look = math.atan2(plan.look[1] - pose.y, plan.look[0] - pose.x)
            err = wrap_angle(look - pose.theta)
            inside = 0.0 if plan.square else math.radians(self.cfg.look_inside_deg)
            if abs(err) <= inside:
                self._looked()
                st.mode = "plan"
                return self._replan(t, pose, free, obstacles)
            st.mode = "look"
            st.target_heading = look - math.copysign(inside, err)
            st.status = "looking towards the unexplored space"
            return self._turn(t, pose, free, obstacles)
        st.mode = "plan"
        return self._replan(t, pose, free, obstacles)

    def _can_escape(self) -> bool:
        """Whether an escape along the track may start: on, not under way, and
        the robot has moved (a track to follow)."""
        st = self._state
        return self.cfg.escape_track and not st.escaping and len(st.track) >= 2

    def _looked(self) -> None:
        """The frontier at the goal has been looked at. The viewpoint is not used
        again; a frontier looked at twice (from two viewpoints) is given up.
        An escape along the track ends here: the robot is out."""
        st = self._state
        cfg = self.cfg
        st.escaping = False
        if st.plan is not None:
            look = st.plan.look
            st.viewpoints.append(st.plan.goal.copy())
            again = [p for p in st.looked if np.linalg.norm(p - look) <= cfg.visited_radius]
            if again:
                st.given_up.append((look, cfg.visited_radius))
            st.looked.append(look.copy())
        st.plan = None

    def _on_bump(self, pose: SE2) -> None:
        st = self._state
        ahead = np.array([math.cos(pose.theta), math.sin(pose.theta)])
        st.bumps.append(pose.translation + ahead * (self.radius + 0.5 * self.cfg.bump_radius))
        st.plan = None
        st.mode = "backoff"
        st.backoff_from = pose.translation.copy()
        st.status = "bumped: backing off"

    def _backoff(self, pose: SE2, free: FreeSpace) -> ExploreStep:
        st = self._state
        assert st.backoff_from is not None
        if np.linalg.norm(pose.translation - st.backoff_from) >= self.cfg.backoff_distance:
            st.mode = "plan"
            return self._step(VelocityCommand.stop(), "backed off")
        back = np.array([math.cos(pose.theta), math.sin(pose.theta)]) * -0.1
        behind = pose.translation + back
        grid = self._local_clearance(free, pose.translation, ())
        origin, res = self._window
        if raster.values_at(grid, origin, res, behind[None])[0] < self.radius:
            st.mode = "plan"
            return self._step(VelocityCommand.stop(), "cannot back off: replanning")
        return self._step(VelocityCommand(-self.cfg.backoff_speed, 0.0), st.status)

    # ------------------------------------------------------------------ checks

    def _required(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        """Clearance needed at distance ``s`` along a move: the body radius at
        its start (the robot is there), the radius plus the margin after
        ``margin_ramp``."""
        cfg = self.cfg
        ramp = np.clip(s / max(cfg.margin_ramp, 1e-9), 0.0, 1.0)
        return self.radius + cfg.margin * ramp

    def _blocked(
        self,
        free: FreeSpace,
        obstacles: Sequence[OccupiedCells],
        i0: int,
        i1: int,
        j0: int,
        j1: int,
    ) -> NDArray[np.bool_]:
        """Cells of the window [i0:i1, j0:j1] of ``free``'s raster that the
        obstacle grids or the remembered bumps block."""
        st = self._state
        res = free.resolution
        out = np.zeros((i1 - i0, j1 - j0), dtype=bool)
        ox = free.origin[0] + j0 * res
        oy = free.origin[1] + i0 * res
        for grid in obstacles:
            occ = np.asarray(grid.occupied, dtype=bool)
            if not np.any(occ):
                continue
            gi, gj = np.nonzero(occ)
            g_res = float(grid.resolution)
            gx = grid.origin[0] + (gj + 0.5) * g_res
            gy = grid.origin[1] + (gi + 0.5) * g_res
            to_frame = getattr(grid, "to_frame", None)
            if isinstance(to_frame, SE2):
                moved = to_frame.apply(np.stack([gx, gy], axis=-1))
                gx, gy = moved[:, 0], moved[:, 1]
            half = max(1, int(math.ceil(0.5 * g_res / res)))
            cj = np.floor((gx - ox) / res).astype(np.int64)
            ci = np.floor((gy - oy) / res).astype(np.int64)
            for di in range(-half + 1, half):
                for dj in range(-half + 1, half):
                    ii, jj = ci + di, cj + dj
                    ok = (ii >= 0) & (ii < out.shape[0]) & (jj >= 0) & (jj < out.shape[1])
                    out[ii[ok], jj[ok]] = True
        r = self.cfg.bump_radius / res
        for b in st.bumps:
            c = ((b[0] - ox) / res - 0.5, (b[1] - oy) / res - 0.5)
            cv2.circle(
                out.view(np.uint8), (int(round(c[0])), int(round(c[1]))), int(math.ceil(r)), 1, -1
            )
        return out

    def _local_clearance(
        self,
        free: FreeSpace,
        centre_or_lo: NDArray[np.float64],
        obstacles: Sequence[OccupiedCells],
        hi: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float32]:
        """Clearance over a window around a point (or a box); sets ``self._window``
        to (origin, resolution) of the returned grid."""
        res = free.resolution
        pad = self.radius + self.cfg.margin + 3 * res
        lo = centre_or_lo - pad
        hi_ = (centre_or_lo if hi is None else hi) + pad
        h, w = free.shape
        j0 = max(0, int(math.floor((lo[0] - free.origin[0]) / res)))
        i0 = max(0, int(math.floor((lo[1] - free.origin[1]) / res)))
        j1 = min(w, int(math.ceil((hi_[0] - free.origin[0]) / res)) + 1)
        i1 = min(h, int(math.ceil((hi_[1] - free.origin[1]) / res)) + 1)
        origin = (free.origin[0] + j0 * res, free.origin[1] + i0 * res)
        self._window = (origin, res)
        if j1 <= j0 or i1 <= i0:
            return np.zeros((1, 1), np.float32)
        return self._clearance(free, obstacles, i0, i1, j0, j1)

    def _clearance(
        self,
        free: FreeSpace,
        obstacles: Sequence[OccupiedCells],
        i0: int,
        i1: int,
        j0: int,
        j1: int,
    ) -> NDArray[np.float32]:
        """Clearance (m) over the window [i0:i1, j0:j1] of ``free``'s raster.

        The robot's centre may be near the merged free space and the doorway
        passages, less what the obstacle grids and the bumps block. Its own
        track counts as clear enough for its centre: it has been there. Marks
        a later view puts on it (a jamb's inflated foot, an open leaf's marks,
        a ribbon across a doorway seen from inside the room) would otherwise
        shut it in. With ``passable_track`` all of its recent track, with
        ``doorway_track`` the track through the doorways (within a door's
        width and the robot's clearance of its line: where it came into a
        room is its way out) where no confirmed match or low obstacle has
        been seen within the robot's reach since; while it escapes
        (``escape_track``) all of its track of the last ``escape_memory``
        where no match has been seen within its reach since.
        """
        cfg = self.cfg
        blocked = self._blocked(free, obstacles, i0, i1, j0, j1)
        usable = (free.free[i0:i1, j0:j1] | self._passages(free, i0, i1, j0, j1)) & ~blocked
        clear = raster.clearance(usable, free.resolution)
        track = np.zeros(clear.shape, dtype=bool)
        # Track cells kept where no mark that may be real lies within the
        # body's reach (the marks are inflated past what was seen, 5 cm or
        # more: the body may come within the margin of their edge).
        cells = free.cells[i0:i1, j0:j1]
        vetted: list[tuple[NDArray[np.bool_], NDArray[np.bool_]]] = []
        if cfg.passable_track or cfg.doorway_track:
            recent = self._track_cells(free, i0, i1, j0, j1, cfg.track_memory) & ~blocked
            if cfg.passable_track:
                track = recent
            else:
                # Through a doorway, unless a confirmed match or a low obstacle
                # has been seen within its reach since (someone standing in
                # the doorway).
                door = recent & self._door_zones(free, i0, i1, j0, j1)
                vetted.append((door, (cells & (LOW | CONFIRMED)) > 0))
        if self._state.escaping:
            way_out = self._track_cells(free, i0, i1, j0, j1, cfg.escape_memory) & ~blocked
            # Low marks on it are the floor band's errors (it drove over that
            # floor, and low furniture does not walk); a match there is what
            # the newest views see now (a jamb where the pose has drifted
            # since, someone standing in its way).
            match = ((cells & OBSTACLE) > 0) & ((cells & RIBBON) == 0)
            vetted.append((way_out, match | ((cells & CONFIRMED) > 0)))
        for way, sure in vetted:
            if np.any(way) and np.any(sure):
                way = way & (raster.clearance(~sure, free.resolution) >= self.radius - cfg.margin)
            track |= way
        if np.any(track):
            # Just above the need (float32 would round it below).
            need = np.float32(self.radius + self.cfg.margin + 1e-4)
            clear[track] = np.maximum(clear[track], need)
        return clear

    def _track_cells(
        self, free: FreeSpace, i0: int, i1: int, j0: int, j1: int, memory: float
    ) -> NDArray[np.bool_]:
        """Cells of the window [i0:i1, j0:j1] the robot's track of the last
        ``memory`` m of travel crosses (its steps drawn as lines a cell
        either side, the pose's own error; a jump of the pose by a correction
        is no step)."""
        out = np.zeros((i1 - i0, j1 - j0), np.uint8)
        st = self._state
        if len(st.track) < 2 or not out.size:
            # No step yet (turning on the spot): no way back to keep.
            return out.astype(bool)
        first = int(np.searchsorted(np.asarray(st.track_at), st.track_at[-1] - memory))
        if len(st.track) - first < 2:
            return out.astype(bool)
        res = free.resolution
        pts = np.asarray(st.track[first:])
        ox = free.origin[0] + j0 * res
        oy = free.origin[1] + i0 * res
        fixed = np.round(((pts - [ox, oy]) / res - 0.5) * 16).astype(np.int32)
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        runs = np.split(fixed, np.flatnonzero(step > 4.0 * res) + 1)
        lines = [r.reshape(-1, 1, 2) for r in runs if r.shape[0] >= 2]
        if lines:
            cv2.polylines(out, lines, False, 1, 3, cv2.LINE_8, 4)
        return out.astype(bool)

    def _door_reach(self, width: float) -> float:
        """How far either side of a doorway's line its zone reaches, m: an
        open leaf's length (the door's width) and then until free space with
        room for the robot (twice the clearance it needs)."""
        return width + 2.0 * (self.radius + self.cfg.margin) + self.cfg.doorway_jamb_zone

    def _in_doorway(self, p: NDArray[np.float64]) -> bool:
        """Whether the robot's body at ``p`` (model frame) reaches into a
        doorway's passage (between the jambs, ``doorway_depth`` plus the body
        radius of the door's line)."""
        for a, b in self._doorways:
            width = float(np.linalg.norm(b - a))
            if width <= 0.0:
                continue
            u = (b - a) / width
            d = p - a
            along = float(d @ u)
            across = abs(float(d[0] * -u[1] + d[1] * u[0]))
            if 0.0 <= along <= width and across <= self.cfg.doorway_depth + self.radius:
                return True
        return False

    def _door_zones(self, free: FreeSpace, i0: int, i1: int, j0: int, j1: int) -> NDArray[np.bool_]:
        """Cells of the window [i0:i1, j0:j1] between a doorway's jambs and
        within its width (an open leaf's length) plus twice the robot's
        clearance of its line, either side."""
        out = np.zeros((i1 - i0, j1 - j0), dtype=bool)
        for a, b in self._doorways:
            width = float(np.linalg.norm(b - a))
            if width <= 0.0:
                continue
            u = (b - a) / width
            n = np.array([-u[1], u[0]])
            reach = self._door_reach(width)
            corners = np.array([a + reach * n, a - reach * n, b + reach * n, b - reach * n])
            frame = _door_frame(free, corners, a, u, n, (i0, i1, j0, j1))
            if frame is None:
                continue
            win, along, normal = frame
            across = np.abs(normal)
            out[win] |= (along >= 0.0) & (along <= width) & (across <= reach)
        return out

    def _passages(self, free: FreeSpace, i0: int, i1: int, j0: int, j1: int) -> NDArray[np.bool_]:
        """Doorway passages in the window [i0:i1, j0:j1] of ``free``'s raster.

        The free space marks what stands at a jamb (its foot, an open door's
        leaf at the hinge) solid with a radius and keeps a margin from it, as
        it must for objects it knows only roughly: two jambs then close a
        90 cm doorway to a 65 cm robot. A door the wall model found has its
        jambs localised to a few centimetres, so the passage between them
        (``doorway_jamb_clearance`` from each, ``doorway_depth`` either side
        of the door's line) takes their place: within ``doorway_jamb_zone``
        of its sides the free space's solid marks are the jambs' inflated
        ones and give way (and the jambs' feet, never inside a view, count
        as seen); elsewhere a cell is passable when it was seen free and is
        not marked solid: by a low obstacle or a match, or with
        ``doorway_confirmed_only`` only by a low obstacle or a confirmed match
        (CONFIRMED: a stray match does not shut a room; a closing ribbon
        across the opening, seen from the room, is the plain wall beyond). A
        closed door gives no passage: nothing behind it was seen free.
        """
        out = np.zeros((i1 - i0, j1 - j0), dtype=bool)
        doors = self._doorways
        if not doors.shape[0] or not out.size:
            return out
        cfg = self.cfg
        zone = cfg.doorway_jamb_zone
        cells = free.cells[i0:i1, j0:j1]
        seen = (cells & SEEN) > 0
        # With doorway_confirmed_only, a closing ribbon across the opening
        # (the plain wall beyond it, seen from the room) and a stray match
        # give way; confirmed matches and low obstacles do not.
        sure = (LOW | CONFIRMED) if cfg.doorway_confirmed_only else (LOW | OBSTACLE)
        solid = (cells & sure) > 0
        for (a, b), box in zip(doors, self._boxes, strict=True):
            if box is None:
                continue
            u, n, lo_along, hi_along, back, front = box
            width = float(np.linalg.norm(b - a))
            corners = np.array(
                [a + lo_along * u + s * n for s in (-back, front)]
                + [a + hi_along * u + s * n for s in (-back, front)]
            )
            frame = _door_frame(free, corners, a, u, n, (i0, i1, j0, j1))
            if frame is None:
                continue
            win, along, normal = frame
            across = np.abs(normal)
            lo_along, hi_along = self._trim_to_jambs(
                cells[win], along, across, (lo_along, hi_along), width, free.resolution
            )
            if hi_along <= lo_along:
                continue
            inside = (along >= lo_along) & (along <= hi_along) & (normal >= -back)
            inside &= normal <= front
            side = np.minimum(along - lo_along, hi_along - along) <= zone
            foot = side & (across <= zone)
            ok = inside & (seen[win] | foot) & (~solid[win] | side)
            out[win] |= ok
        return out

    def _trim_to_jambs(
        self,
        cells: NDArray[np.uint8],
        along: NDArray[np.float64],
        across: NDArray[np.float64],
        extent: tuple[float, float],
        width: float,
        res: float,
    ) -> tuple[float, float]:
        """A passage's extent (lo, hi along the door from jamb a, m; the door
        ``width`` m wide) kept clear of the jambs the views see.

        A confirmed match on the door's line inside the opening is a jamb
        nearer than the wall model has it (a door found too wide, or the pose
        drifted since it was found): the passage keeps its jamb clearance
        from that one instead, else it would lead the body into the jamb.
        Its mark reaches ``mark_radius`` (plus half a cell of rounding) past
        the edge it marks."""
        lo, hi = extent
        zone = self.cfg.doorway_jamb_zone
        jc = self.cfg.doorway_jamb_clearance
        mark = ((cells & CONFIRMED) > 0) & (across <= zone)
        if not np.any(mark):
            return lo, hi
        at = along[mark]
        reach = self.mark_radius + 0.5 * res
        side_a = at[(at > 0.0) & (at < lo + zone)]
        side_b = at[(at < width) & (at > hi - zone)]
        if side_a.shape[0]:
            lo = max(lo, float(side_a.max()) - reach + jc)
        if side_b.shape[0]:
            hi = min(hi, float(side_b.min()) + reach - jc)
        return lo, hi

    def _move_clear(
        self,
        pose: SE2,
        free: FreeSpace,
        obstacles: Sequence[OccupiedCells],
        waypoint: NDArray[np.float64],
        extra: float = 0.0,
    ) -> bool:
        """The swept footprint from here to ``waypoint``, ``extra`` wider, stays
        in free space (the speed profile stops the robot at the waypoint)."""
        here = pose.translation
        lo = np.minimum(here, waypoint) - extra
        hi = np.maximum(here, waypoint) + extra
        clear = self._local_clearance(free, lo, obstacles, hi)
        origin, res = self._window

        def required(s: NDArray[np.float64]) -> NDArray[np.float64]:
            return self._required(s) + extra

        return raster.swept_clear(clear, origin, res, here, waypoint, required)

    # ------------------------------------------------------------------ planning

    def _plan(
        self, pose: SE2, free: FreeSpace, obstacles: Sequence[OccupiedCells]
    ) -> tuple[_Plan | None, str]:
        """The next move towards the best frontier, or (None, why not)."""
        cfg = self.cfg
        st = self._state
        res = free.resolution
        k = max(1, int(round(cfg.plan_resolution / res)))
        pres = k * res
        h, w = free.shape
        clear = self._clearance(free, obstacles, 0, h, 0, w)
        need = self.radius + cfg.margin
        ok_p = raster.pool(clear >= need, k, "max")
        clear_p = raster.pool(clear, k, "max").astype(np.float64)
        here = pose.translation
        ri = int(math.floor((here[1] - free.origin[1]) / pres))
        rj = int(math.floor((here[0] - free.origin[0]) / pres))
        hp, wp = ok_p.shape
        if not (0 <= ri < hp and 0 <= rj < wp):
            return None, "outside the free space"
        start = self._start_cell(ok_p, (ri, rj), free, clear, pose, pres)
        if start is None:
            return None, "no free space to move into"

        # Frontiers at the planning resolution.
        seen_p = raster.pool(free.seen, k, "max")
        obst_p = raster.pool(free.obstacle, k, "max")
        if self._closed.shape[0]:
            wall = np.zeros(obst_p.shape, np.uint8)
            ends = (self._closed - np.array(free.origin)) / pres - 0.5
            for a, b in np.round(ends * 16).astype(np.int64):
                cv2.line(wall, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), 1, 3, cv2.LINE_8, 4)
            # Where the merged free space lies across a wall segment, views
            # have seen through it: no wall stands there (a spine along an
            # open door's leaf drawn on across the corridor, say).
            seen_through = raster.pool(free.free, k, "min")
            obst_p = obst_p | ((wall > 0) & ~seen_through)
        unknown = (~seen_p & ~obst_p).astype(np.uint8)
        unknown = np.pad(unknown, 1, constant_values=1)
        core = cv2.erode(unknown, np.ones((3, 3), np.uint8))
        near = cv2.dilate(core, np.ones((5, 5), np.uint8))[1:-1, 1:-1].astype(bool)
        frontier = seen_p & near & ~obst_p
        st.skipped = [
            (p, at) for p, at in st.skipped if np.linalg.norm(at - here) < cfg.visited_radius
        ]
        # What stopped the moves is often where the robot stood (the marks of
        # the doorway it was in): from elsewhere, a target given up for that
        # is tried once more.
        back = [
            (p, at) for p, at in st.blocked_at if np.linalg.norm(at - here) >= cfg.retry_distance
        ]
        if back:
            st.blocked_at = [(p, at) for p, at in st.blocked_at if not any(p is q for q, _ in back)]
            st.retried += [p for p, _ in back]
            st.given_up = [(c, r) for c, r in st.given_up if not any(c is q for q, _ in back)]
        avoid = st.given_up + [(p, cfg.visited_radius) for p, _ in st.skipped]
        if avoid:
            mask = np.zeros(frontier.shape, np.uint8)
            for centre, radius in avoid:
                cx = (centre[0] - free.origin[0]) / pres - 0.5
                cy = (centre[1] - free.origin[1]) / pres - 0.5
                cv2.circle(mask, (round(cx), round(cy)), math.ceil(radius / pres), 1, -1)
            frontier &= mask == 0
        if not np.any(frontier):
            st.frontiers = np.zeros((0, 2))
            return None, "no frontier left"
        n_lab, labels, stats, centroids = cv2.connectedComponentsWithStats(
            frontier.astype(np.uint8), connectivity=8
        )
        # A cluster's value: the unknown area within gain_radius of it that lies
        # nearer to it than to any other cluster (what looking there may reveal:
        # a doorway into an unseen room is worth more than its width).
        dist_f, cluster_of, _ = _nearest_frontier(frontier, labels)
        dist_f = dist_f * pres
        around = (unknown[1:-1, 1:-1] > 0) & (dist_f <= cfg.gain_radius)
        gain = np.bincount(cluster_of[around], minlength=n_lab)[:n_lab] * pres * pres
        # ... at most its length times gain_radius (a leak of one cell through
        # a wall corner is not worth all that lies behind the wall).
        length = np.bincount(labels[frontier], minlength=n_lab)[:n_lab] * pres
        gain = np.minimum(gain, length * cfg.gain_radius)
        big = np.zeros(n_lab, dtype=bool)
        big[1:] = gain[1:] >= cfg.min_frontier
        st.frontiers = np.stack(
            [
                free.origin[0] + (centroids[big, 0] + 0.5) * pres,
                free.origin[1] + (centroids[big, 1] + 0.5) * pres,
            ],
            axis=-1,
        ).reshape(-1, 2)
        if not np.any(big):
            return None, "no frontier left"
        # Distance from every cell to the nearest frontier cell worth going for.
        frontier &= big[labels]
        dist_f, cluster_of, nearest_cell = _nearest_frontier(frontier, labels)
        dist_f = dist_f * pres

        cost = 1.0 + cfg.clearance_weight * np.clip(
            (cfg.preferred_clearance - clear_p) / cfg.preferred_clearance, 0.0, 1.0
        )
        geo, pred = raster.geodesic(ok_p, cost, start, pres)
        reach = np.isfinite(geo) & (dist_f >= cfg.min_look_distance)
        if st.viewpoints:
            used = np.zeros(reach.shape, np.uint8)
            for v in st.viewpoints:
                cx_ = (v[0] - free.origin[0]) / pres - 0.5
                cy_ = (v[1] - free.origin[1]) / pres - 0.5
                cv2.circle(
                    used, (round(cx_), round(cy_)), math.ceil(cfg.visited_radius / pres), 1, -1
                )
            reach &= used == 0
        clear_sight = seen_p & ~obst_p
        distances = [cfg.look_distance]
        if cfg.far_look_distance > cfg.look_distance:
            # When none is in sight from near enough: from farther, the view
            # re-sees what lies between (stray marks that narrow the way there).
            distances.append(cfg.far_look_distance)
        for distance in distances:
            ci, cj = self._in_sight(
                reach & (dist_f <= distance), nearest_cell, clear_sight, distance, pres
            )
            if ci.shape[0]:
                break
        lab = cluster_of[ci, cj]
        cx = free.origin[0] + (centroids[lab, 0] + 0.5) * pres
        cy = free.origin[1] + (centroids[lab, 1] + 0.5) * pres
        value = np.minimum(gain[lab], cfg.max_frontier_gain)
        # Square-on views of the doorways whose rooms are still unseen: each
        # a target of its own (label n_lab + d), worth a whole room.
        di, dj, dx_, dy_ = self._door_views(free, geo, pres)
        n_door = di.shape[0]
        ci, cj = np.concatenate([ci, di]), np.concatenate([cj, dj])
        lab = np.concatenate([lab, n_lab + np.arange(n_door)])
        cx, cy = np.concatenate([cx, dx_]), np.concatenate([cy, dy_])
        value = np.concatenate([value, np.full(n_door, cfg.max_frontier_gain)])
        if ci.shape[0] == 0:
            return None, "no frontier reachable"
        # Time to get to each candidate and look: turn towards it, drive the
        # path, turn towards the frontier (rotation is slow, and a look aside
        # is usually followed by a turn back: turn_cost_factor).
        gx = free.origin[0] + (cj + 0.5) * pres
        gy = free.origin[1] + (ci + 0.5) * pres
        first_dir = np.arctan2(gy - here[1], gx - here[0])
        far = np.hypot(gx - here[0], gy - here[1]) > cfg.min_step
        arrive_dir = np.where(far, first_dir, pose.theta)
        look_dir = np.arctan2(cy - gy, cx - gx)
        turn = np.where(far, np.abs(wrap_angle(first_dir - pose.theta)), 0.0)
        turn = turn + np.abs(wrap_angle(look_dir - arrive_dir))
        time = geo[ci, cj] / self.v_max + cfg.turn_cost_factor * turn / self.w_max
        # The quickest candidate of each frontier cluster.
        order = np.lexsort((time, lab))
        first = np.concatenate([[True], lab[order][1:] != lab[order][:-1]])
        pick = order[first]
        ci, cj, lab, cx, cy = ci[pick], cj[pick], lab[pick], cx[pick], cy[pick]
        gx, gy, first_dir, time = gx[pick], gy[pick], first_dir[pick], time[pick]
        utility = value[pick] / (time + cfg.time_offset)
        choice = self._choose(utility, first_dir, gx, gy)
        goal_cell = (int(ci[choice]), int(cj[choice]))
        cells = raster.trace(pred, goal_cell)
        # Each planning cell stands for its sub-cell of most clearance.
        best_r, best_c = raster.pool_argmax(clear, k)
        sub_r = best_r[cells[:, 0], cells[:, 1]]
        sub_c = best_c[cells[:, 0], cells[:, 1]]
        path = np.stack(
            [free.origin[0] + (sub_c + 0.5) * res, free.origin[1] + (sub_r + 0.5) * res], axis=-1
        )
        if start != (ri, rj):
            path = np.concatenate([here[None], path])
        else:
            path[0] = here
        goal = path[-1].copy()
        square = bool(lab[choice] >= n_lab)
        if square:
            look = np.array([float(cx[choice]), float(cy[choice])])
        else:
            members = labels == lab[choice]
            mi, mj = np.nonzero(members)
            mx = free.origin[0] + (mj + 0.5) * pres
            my = free.origin[1] + (mi + 0.5) * pres
            dd = np.hypot(mx - goal[0], my - goal[1])
            close = dd <= float(dd.min()) + cfg.look_distance
            look = np.array([float(mx[close].mean()), float(my[close].mean())])
        waypoint = self._waypoint(path, free, clear, pose)
        if waypoint is None:
            # Not this target from here (the path is too tight for a straight
            # move); from elsewhere it may be (skipped while the robot stays).
            st.skipped.append((look, here.copy()))
            return None, "blocked"
        return _Plan(goal, waypoint, path, look, square), ""

    @staticmethod
    def _in_sight(
        cand: NDArray[np.bool_],
        nearest_cell: tuple[NDArray[np.intp], NDArray[np.intp]],
        clear_sight: NDArray[np.bool_],
        look_distance: float,
        pres: float,
    ) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """The candidate viewpoints (rows, columns) whose nearest frontier cell
        is in sight: the straight line to it crosses only cells seen free (not
        through a wall into the room behind it, but through its doorway)."""
        ci, cj = np.nonzero(cand)
        ti, tj = nearest_cell[0][ci, cj], nearest_cell[1][ci, cj]
        n_s = int(math.ceil(look_distance / pres)) + 2
        f = np.linspace(0.0, 1.0, n_s, dtype=np.float32)[None, :]
        si = np.rint(ci[:, None] + (ti - ci)[:, None] * f).astype(np.intp)
        sj = np.rint(cj[:, None] + (tj - cj)[:, None] * f).astype(np.intp)
        in_sight = np.all(clear_sight[si, sj], axis=1)
        return ci[in_sight], cj[in_sight]

    def _door_views(
        self, free: FreeSpace, geo: NDArray[np.float64], pres: float
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
        """Viewpoints square in front of the doorways whose far side is still
        mostly unseen: ``door_view_distance`` from the door's centre along its
        normal, on a side the robot can reach (``geo``, the planning grid's
        path lengths). A doorway seen at a slant shows a sliver of its room;
        seen square-on, the whole width. Returns the viewpoints' planning
        cells (rows, columns) and the points to look at (x, y), model frame."""
        cfg = self.cfg
        st = self._state
        rows: list[int] = []
        cols: list[int] = []
        looks: list[NDArray[np.float64]] = []
        hp, wp = geo.shape
        res = free.resolution
        r_cells = max(1, int(round(cfg.door_view_probe / res)))
        for a, b in self._doorways:
            centre = 0.5 * (a + b)
            u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-9)
            n = np.array([-u[1], u[0]])
            for side in (1.0, -1.0):
                view = centre + side * cfg.door_view_distance * n
                beyond = centre - side * (cfg.door_view_probe + cfg.doorway_depth) * n
                pi = int(math.floor((view[1] - free.origin[1]) / pres))
                pj = int(math.floor((view[0] - free.origin[0]) / pres))
                if not (0 <= pi < hp and 0 <= pj < wp) or not np.isfinite(geo[pi, pj]):
                    continue
                if any(np.linalg.norm(v - view) <= cfg.visited_radius for v in st.viewpoints):
                    continue
                if any(np.linalg.norm(c - beyond) <= r for c, r in st.given_up):
                    continue
                # How much of the far side has been seen.
                bi = int(math.floor((beyond[1] - free.origin[1]) / res))
                bj = int(math.floor((beyond[0] - free.origin[0]) / res))
                win = free.seen[
                    max(0, bi - r_cells) : bi + r_cells + 1, max(0, bj - r_cells) : bj + r_cells + 1
                ]
                if win.size and float(win.mean()) > 0.5:
                    continue
                rows.append(pi)
                cols.append(pj)
                looks.append(beyond)
        if not rows:
            empty = np.zeros(0, np.intp)
            return empty, empty, np.zeros(0), np.zeros(0)
        pts = np.array(looks)
        return np.array(rows, np.intp), np.array(cols, np.intp), pts[:, 0], pts[:, 1]

    def _choose(
        self,
        utility: NDArray[np.float64],
        direction: NDArray[np.float64],
        gx: NDArray[np.float64],
        gy: NDArray[np.float64],
    ) -> int:
        """The target to go for: the best; when the free space bifurcates
        (targets nearly as good lie in directions ``bifurcation_deg`` apart),
        a seeded random choice between the branches; the current goal while it
        stays among the good ones (no dithering)."""
        cfg = self.cfg
        st = self._state
        best = int(np.argmax(utility))
        good = np.flatnonzero(utility >= (1.0 - cfg.choice_tolerance) * utility[best])
        if st.plan is not None:
            d = np.hypot(gx[good] - st.plan.goal[0], gy[good] - st.plan.goal[1])
            if d.shape[0] and float(d.min()) <= cfg.look_distance:
                return int(good[int(np.argmin(d))])
        # One representative (the best) per branch of directions.
        branches: list[int] = []
        for m in good[np.argsort(-utility[good], kind="stable")]:
            apart = all(
                abs(wrap_angle(direction[m] - direction[b])) > math.radians(cfg.bifurcation_deg)
                for b in branches
            )
            if apart:
                branches.append(int(m))
        if len(branches) == 1:
            return branches[0]
        return branches[int(self._rng.integers(len(branches)))]

    def _start_cell(
        self,
        ok_p: NDArray[np.bool_],
        cell: tuple[int, int],
        free: FreeSpace,
        clear: NDArray[np.float32],
        pose: SE2,
        pres: float,
    ) -> tuple[int, int] | None:
        """The planning cell to start from: the robot's, or the nearest
        passable one the robot can reach straight inside free space."""
        if ok_p[cell]:
            return cell
        r = int(math.ceil(self.cfg.margin_ramp / pres)) + 1
        i0, j0 = max(0, cell[0] - r), max(0, cell[1] - r)
        sub = ok_p[i0 : cell[0] + r + 1, j0 : cell[1] + r + 1]
        ii, jj = np.nonzero(sub)
        if ii.shape[0] == 0:
            return None
        ii, jj = ii + i0, jj + j0
        centres = np.stack(
            [free.origin[0] + (jj + 0.5) * pres, free.origin[1] + (ii + 0.5) * pres], axis=-1
        )
        d = np.linalg.norm(centres - pose.translation, axis=1)
        for m in np.argsort(d, kind="stable"):
            if raster.swept_clear(
                clear, free.origin, free.resolution, pose.translation, centres[m], self._required
            ):
                return int(ii[m]), int(jj[m])
        return None

    def _waypoint(
        self, path: NDArray[np.float64], free: FreeSpace, clear: NDArray[np.float32], pose: SE2
    ) -> NDArray[np.float64] | None:
        """The end of the next straight move: a step towards the farthest path
        point within ``carrot_distance`` that the swept footprint reaches
        straight inside free space (string pulling: the path's wiggles are
        smoothed out, so the robot does not turn to and fro); failing that, the
        farthest path point within the step length that the footprint reaches."""
        cfg = self.cfg
        here = pose.translation
        c_here = float(raster.values_at(clear, free.origin, free.resolution, here[None])[0])
        step = min(cfg.max_step, max(cfg.min_step, cfg.step_gain * c_here))
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        along = np.concatenate([[0.0], np.cumsum(seg)])
        aims = np.flatnonzero((along > step + 1e-9) & (along <= cfg.carrot_distance + 1e-9))
        for m in aims[::-1]:
            # The farthest path point in line of sight (the whole straight
            # move to it stays in free space): string pulling.
            to = path[m] - here
            d = float(np.linalg.norm(to))
            if d <= 1e-9:
                continue
            if raster.swept_clear(
                clear, free.origin, free.resolution, here, path[m], self._required
            ):
                return here + to * min(1.0, step / d)
        within = np.flatnonzero((along <= step + 1e-9) & (along > 0.0))
        if within.shape[0] == 0:
            within = np.array([min(1, path.shape[0] - 1)])
        for m in within[::-1]:
            end = path[m]
            if float(np.linalg.norm(end - here)) < cfg.arrive_distance:
                continue  # no progress: it would arrive at once and plan again
            if raster.swept_clear(clear, free.origin, free.resolution, here, end, self._required):
                return end.copy()
        return None


def _segments(name: str, segs: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """``segs`` as a (K, 2, 2) float array (none: empty); a clear error otherwise."""
    if segs is None:
        return np.zeros((0, 2, 2))
    arr = np.asarray(segs, dtype=float)
    if arr.ndim != 3 or arr.shape[1:] != (2, 2):
        raise ValueError(f"ExplorePlanner.update: {name} must be (K, 2, 2), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"ExplorePlanner.update: {name} must be finite")
    return arr


def _nearest_frontier(
    frontier: NDArray[np.bool_], labels: NDArray[np.int32]
) -> tuple[NDArray[np.float32], NDArray[np.int64], tuple[NDArray[np.intp], NDArray[np.intp]]]:
    """Distance (cells) from every cell to the nearest frontier cell, that
    cell's cluster label, and its row and column."""
    src = np.where(frontier, 0, 1).astype(np.uint8)
    dist, nearest = cv2.distanceTransformWithLabels(
        src, cv2.DIST_L2, cv2.DIST_MASK_5, labelType=cv2.DIST_LABEL_PIXEL
    )
    fi, fj = np.nonzero(frontier)
    # DIST_LABEL_PIXEL numbers the zero pixels in raster order from 1.
    pixel_cluster = np.zeros(fi.shape[0] + 1, dtype=np.int64)
    pixel_cluster[1:] = labels[fi, fj]
    k = np.clip(nearest, 1, max(1, fi.shape[0])) - 1
    if fi.shape[0] == 0:
        zero = np.zeros(frontier.shape, np.intp)
        return dist, np.zeros(frontier.shape, np.int64), (zero, zero)
    return dist, pixel_cluster[np.clip(nearest, 0, fi.shape[0])], (fi[k], fj[k])


def _door_frame(
    free: FreeSpace,
    corners: NDArray[np.float64],
    a: NDArray[np.float64],
    u: NDArray[np.float64],
    n: NDArray[np.float64],
    window: tuple[int, int, int, int],
) -> tuple[tuple[slice, slice], NDArray[np.float64], NDArray[np.float64]] | None:
    """The cells of ``free``'s window (i0, i1, j0, j1) around ``corners``
    (model frame) in a door's frame: the slice of the window, and each cell
    centre's coordinate along ``u`` and along ``n`` from ``a``, m. None when
    the box lies outside the window."""
    i0, i1, j0, j1 = window
    res = free.resolution
    lo = np.floor((corners.min(axis=0) - free.origin) / res).astype(int)
    hi = np.ceil((corners.max(axis=0) - free.origin) / res).astype(int) + 1
    bj0, bi0 = max(int(lo[0]), j0), max(int(lo[1]), i0)
    bj1, bi1 = min(int(hi[0]), j1), min(int(hi[1]), i1)
    if bj1 <= bj0 or bi1 <= bi0:
        return None
    jj, ii = np.meshgrid(np.arange(bj0, bj1), np.arange(bi0, bi1))
    dx = free.origin[0] + (jj + 0.5) * res - a[0]
    dy = free.origin[1] + (ii + 0.5) * res - a[1]
    win = (slice(bi0 - i0, bi1 - i0), slice(bj0 - j0, bj1 - j0))
    return win, dx * u[0] + dy * u[1], dx * n[0] + dy * n[1]


_Box = tuple[NDArray[np.float64], NDArray[np.float64], float, float, float, float]
"""A doorway passage's frame and extent (see :func:`passage_box`)."""


def passage_box(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    leaves: NDArray[np.float64],
    cfg: ExploreConfig,
) -> _Box | None:
    """The passage of the doorway from jamb ``a`` to jamb ``b`` (model frame, m).

    Returns (u, n, lo, hi, back, front): the door's direction ``u`` and left
    normal ``n``, the passage's extent along ``u`` from ``a`` (``lo`` to
    ``hi``) and along ``n`` (``-back`` to ``front``); None when no robot
    passage is left. By default ``doorway_jamb_clearance`` from each jamb and
    ``doorway_depth`` either side of the line. An open leaf standing at a
    jamb (a segment of ``leaves`` (L, 2, 2) with an end within
    ``doorway_leaf_snap`` of it, within ``doorway_leaf_deg`` of the normal,
    longer than ``doorway_depth`` and not longer than the doorway is wide)
    is as well localised as the jamb: the
    passage runs on along it to its free end (a 90 cm leaf sticks out 90 cm,
    and the free space's margins off its inflated marks would close the
    doorway from that side), and keeps the jamb clearance from the leaf
    wherever the leaf leans into the opening.
    """
    width = float(np.linalg.norm(b - a))
    jc = cfg.doorway_jamb_clearance
    if width <= 2.0 * jc:
        return None
    u = (b - a) / width
    n = np.array([-u[1], u[0]])
    lo, hi = jc, width - jc
    back = front = cfg.doorway_depth
    slope = math.tan(math.radians(cfg.doorway_leaf_deg))
    # Only segments with an end near a jamb can be its leaf (most are not).
    near_jamb = np.zeros(leaves.shape[0], dtype=bool)
    for jamb in (a, b):
        near_jamb |= np.linalg.norm(leaves - jamb, axis=2).min(axis=1) <= cfg.doorway_leaf_snap
    for p, q in leaves[near_jamb]:
        for jamb, at_a in ((a, True), (b, False)):
            dp, dq = float(np.linalg.norm(p - jamb)), float(np.linalg.norm(q - jamb))
            if min(dp, dq) > cfg.doorway_leaf_snap:
                continue
            near, far = (p, q) if dp <= dq else (q, p)
            d = far - near
            dn = float(d @ n)
            if abs(dn) <= cfg.doorway_depth or abs(float(d @ u)) > slope * abs(dn):
                continue
            if float(np.linalg.norm(d)) > width + cfg.doorway_leaf_snap:
                continue  # longer than the door is wide: no leaf of it
            reach = float((far - a) @ n)
            if reach > 0.0:
                front = max(front, reach + cfg.doorway_jamb_zone)
            else:
                back = max(back, -reach + cfg.doorway_jamb_zone)
            ends = ((p - a) @ u, (q - a) @ u)
            if at_a:
                lo = max(lo, float(max(ends)) + jc)
            else:
                hi = min(hi, float(min(ends)) - jc)
    if hi <= lo:
        return None
    return u, n, lo, hi, back, front


def wall_gaps(
    start: NDArray[np.float64],
    end: NDArray[np.float64],
    spine: NDArray[np.intp],
    min_width: float,
    max_width: float,
) -> NDArray[np.float64]:
    """Doorway-wide gaps between neighbouring segments of the same spine.

    ``start``, ``end`` (K, 2) are the wall model's wall (and door) segments,
    ``spine`` (K,) the spine each lies on (-1: none). Consecutive segments
    along a spine whose facing ends lie ``min_width`` to ``max_width`` apart
    enclose an opening in that wall: a doorway by its geometry, whatever its
    look (a door the appearance rules missed, its leaf seen edge-on). The
    wall ends are its jambs. Returns (G, 2, 2) jamb to jamb, by spine and
    along it.
    """
    out: list[NDArray[np.float64]] = []
    for s in np.unique(spine[spine >= 0]):
        sel = np.flatnonzero(spine == s)
        if sel.shape[0] < 2:
            continue
        a, b = start[sel], end[sel]
        d = b - a
        length = np.linalg.norm(d, axis=1)
        u = d[int(np.argmax(length))] / max(float(length.max()), 1e-9)
        if u[0] < 0.0 or (u[0] == 0.0 and u[1] < 0.0):
            u = -u  # gaps in a fixed order: by x (then y) along the spine
        pa, pb = a @ u, b @ u
        lo = np.where(pa <= pb, pa, pb)
        hi = np.where(pa <= pb, pb, pa)
        lo_pt = np.where((pa <= pb)[:, None], a, b)
        hi_pt = np.where((pa <= pb)[:, None], b, a)
        order = np.argsort(lo, kind="stable")
        reach = -np.inf
        reach_pt = None
        for k in order:
            if reach_pt is not None and lo[k] > reach:
                gap = lo_pt[k] - reach_pt
                w = float(np.linalg.norm(gap))
                if min_width <= w <= max_width:
                    out.append(np.stack([reach_pt, lo_pt[k]]))
            if hi[k] > reach:
                reach, reach_pt = float(hi[k]), hi_pt[k]
    return np.array(out, dtype=np.float64).reshape(-1, 2, 2)
