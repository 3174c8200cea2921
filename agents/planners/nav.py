"""`vtpc-nav`, the default navigation stack: VTPC as the reactive layer of a full stack.

The paper's VTPC (agents/vtpc.py) steers; what it lacks as a purely reactive planner comes
from layers around it, each from the robot's own task and scans only (other robots are
echoes, nothing is shared):

1. **Memory and a route** (agents/nav/grid.py, route.py): an occupancy grid from the robot's sonar
   and a D* Lite route on it. The route's way-point `route_lookahead` ahead becomes VTPC's
   variable target, so the paper's force model (eqs. 6-9) still picks the way-point the
   fuzzy controller drives to, but towards a target that leads out of traps, through doors
   and along slaloms. The target stays in sight (no farther along the route than the
   robot can drive straight to, and where it can, not through a wall's margin, so round
   a wall end the robot does not cut the corner; where the route's next 2 m keep out of
   every margin, aimed at the farthest route vertex in sight within them, not along the
   route's staircase of cells, `route_aim`); the route itself keeps to the middle of
   gaps (a dearer inner margin); VTPC's way-point is turned towards it when the way to the
   way-point crosses a mapped wall and the way to the target does not (`_guard`); and
   within 0.3 m of the goal the robot turns in place to face it (`_final_turn`). While no
   route exists (every way blocked, e.g. by robots standing in a door) the robot follows
   its last route; with none ever, VTPC heads for the goal itself, as in the paper.
2. **Moving echoes** (agents/nav/freespace.py, tracks.py, avoid.py): echoes inside space
   the robot's own cones saw empty are of something that moved; they stay out of the grid
   and are clustered and tracked from pulse to pulse in the world frame, each with a
   velocity estimate; the command is rolled out against every moving track and, when the
   gap would close, the escape that keeps the largest one is sent; on open ground (no walls
   within 1.6 m either side) a moving echo that stays nearer than `avoid_keep` is got
   farther off, unless more than `keep_crowd` tracks are near (a crowd).
   Something coming from ahead also moves the target to the robot's right (keep right,
   pass left to left); in a crowd on open ground the target turns `roundabout` rad right
   (`_roundabout`; the turn rises over 1 s of crowd and falls over 3 s out of it,
   `_crowd_turn`), so a crowd converging on one point circles it as one roundabout
   instead of packing it; and once the robot has met moving echoes the target keeps a
   standing lane right of the route in channels (`SonarRoute.lane`). Last, the robot
   brakes so it could stop before a moving echo close ahead reaches it
   (agents/nav/close.py), and stops driving towards any moving echo, tracked or not,
   nearer than it could stop short of (`close.touch`): a mover that turns into the robot
   meets one standing, not driving into it.
3. **The fleet traffic rule** (agents/traffic.py): lane governor, randomised back-off and
   pass-on-the-right, so robots meeting robots give way instead of pushing (passing right
   only once the robot has tracked a moving echo lately: a wall end backs it off too; the
   side-ahead slow-down for moving echoes only, and a pulse the governor held the robot
   on counts as held: `side_moving`).
4. **The safety governor** (agents/nav/governor.py), wrapped around every planner by the
   registry: no forward speed that cannot stop before the nearest echo in the swept path.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vtpc.agents import fuzzy, traffic, vtpc
from vtpc.agents.nav import avoid, close, freespace, tracks
from vtpc.agents.nav.route import SonarRoute
from vtpc.agents.planners import register, traffic_rule, vtpc_params
from vtpc.agents.planners.dstar import beam_width
from vtpc.protocol.messages import Task


@register("vtpc-nav")
class NavPlanner:
    """Route way-point -> VTPC -> Sugeno wheel speeds -> traffic rule (module docstring)."""

    name = "vtpc-nav"
    # the layers, each switched off by one ablation (`vtpc-nav-no-route`, ...; README)
    use_route = True
    use_tracks = True
    use_traffic = True
    governed = True  # read by agents/planners/__init__.py `make`
    use_close = True  # brake for moving echoes close ahead (agents/nav/close.py)
    use_touch = True  # ... and never drive on towards one within 0.1 m (close.touch)
    # [m] how far along the route VTPC's variable target lies: near enough that the target
    # circle (its diameter robot-target) leaves out the edges of a door the robot is centred in
    route_lookahead = 0.7
    map_every = 2  # [pulses] the grid takes in every second scan (0.1 s: the map barely moves)
    route_keep = 3.0  # [m] of the last route followed on while no route exists
    # [cells] a robot this near a side of its grid window that the fence does not close
    # for `edge_wait_s` [s] grows the window (`SonarRoute` `edge_cells`, `edge_wait`), as
    # one that leaves it does at once
    edge_cells = 2
    edge_wait_s = 5.0
    transient_s = 40.0  # [s] a wall where the sonar saw space this recently is transient
    transient_hold_s = 10.0  # [s] ... until it has stood this long
    unknown_weight = 2.0  # [-] a route through space no beam has reached costs this much more
    forget_young_s = 30.0  # [s] with no way out, walls this young and out of reach go
    # [s] ... once no way out has lasted this long: a far cone's arc across a channel
    # closed it for a pulse, and forgetting then opened false gaps all over the map, each
    # a tour (slalom 3004); meanwhile the robot follows its last route and sees through
    forget_wait_s = 5.0
    # [s] a route whose cost has not fallen `stuck_drop` [m] below where it stood this long
    # ago forgets the walls where moving echoes lay within `moved_s` and that no echo has
    # hit for `unhit_s` (SonarRoute, "No headway"): robots that stood in a corridor, then
    # left while this one was away
    stuck_s = 30.0
    stuck_drop = 0.5
    moved_s = 60.0
    unhit_s = 5.0
    exact_walls = True  # a wall cell blocks round where its echo lay, not round its centre
    # [m] a cone echo farther than this only confirms walls already on the grid: its arc
    # (0.63 m at 1.2 m) is too wide to place a new one (a corridor's walls, met at the
    # cone's edge 1.9 m ahead, were put on its axis, across the corridor)
    sure_range = 1.2
    # [m] the target's standing offset to the right of the route, where the grid leaves room
    # (SonarRoute.lane): robots meeting in a corridor already keep to opposite sides
    lane_offset = 0.4
    lane_fade = 1.5  # [m] ... shrinking to 0 over the last this much to the goal
    # [s] ... kept for this long after the last moving echo the robot tracked: a lane is
    # for sharing a corridor; a robot that has met nobody takes the route's own line
    lane_memory_s = 60.0
    # the target is no farther along the route than the robot can drive straight to
    # (SonarRoute.waypoint `sight`): round a wall end it does not lie behind the end
    target_in_sight = True
    # ... and first out of the walls' soft margins (`SonarRoute.waypoint` `sight_wide`):
    # a straight way that grazes a wall end's hard cover cut the corner, and the robot was
    # held by it (slaloms 1005, 1027: back-off, back, again, out of time)
    target_wide = True
    # [m] the inner part of the margin, dearer (SonarRoute `near`): routes keep to the
    # middle of a gap where it has room
    near_margin = 0.1
    # [m] a transient cell (something that came: another robot) blocks only where its echo
    # lies within the robot radius less this of a cell's centre (`SonarRoute`
    # `hard_transient`); nearer than the radius it is inner margin, so two robots that pass
    # in a corridor keep a route between them. A wall's blocks the full radius: squeezed
    # too (`hard`, until this version), the route led between the posts of a fence, 0.2-0.4
    # m apart but with echoes on their faces 0.5-1 m apart, and tried gap after gap
    # (slaloms 9000-9099 and 9300-9379: 160 / 180 reach squeezed, 170 / 180 not)
    route_squeeze = 0.1
    # the traffic rule's side-ahead slow-down reads this pulse's moving echoes only (a wall
    # beside the robot does not converge: 0.1 m off a wall end in a slalom's 0.9 m gap it
    # held the robot and backed it off, again and again), and a pulse on which the robot,
    # sent more than `stall_speed` [m/s] forward, moved at under half that (the governor,
    # after the rule, held it) counts as held, so a robot wedged at a wall end still backs
    # off (slalom 7204 stood still from 42 s without it): slaloms 9000-9099 and 9300-9379
    # 172 / 180 against 170, corridors and door swaps 9000-9099 496 / 498 against 495
    side_moving = True
    stall_speed = 0.05  # [m/s]
    # [m] where the route's next this many metres keep out of every margin, the target lies
    # `route_lookahead` towards the farthest route vertex within them that the robot can
    # drive straight to out of the soft margins (`SonarRoute.waypoint` `aim`), not on the
    # route's staircase of cell centres (the 64-robot swap 125.6 s against 137.2)
    route_aim = 2.0
    # VTPC's way-point never leads into a mapped wall while the target is in sight
    # (`_guard`): in a channel narrower than about 1 m the repulsion of the nearer side
    # pointed the robot into the other
    guard_waypoint = True
    final_radius = 0.3  # [m] ... near the goal, turn in place to face it (`_final_turn`)
    final_angle = 0.35  # [rad] ... when it lies more than this off the heading
    # [m] on open ground (no walls within 1.6 m either side, `SonarRoute.walled`), a moving
    # echo nearer than this is to be got farther off, not only kept from contact
    # (`AvoidParams.keep`): a random mover circling a robot that pivots towards its
    # way-point hit it in the end, after 2-8 s of being a threat; in a corridor robots must
    # pass closer than this, and the lane and the traffic rule sort them out
    avoid_keep = 0.8
    # [s] ... once a track has stayed that near this long: robots crossing in a circle swap
    # pass within it for a moment, and keeping off them at once made the swaps 29 % longer
    keep_linger_s = 1.0
    # [tracks] ... and only while at most this many confirmed tracks are within
    # `keep_crowd_range` [m] of the disc: in a crowd every neighbour lingers near, and
    # getting farther off each made the 64-robot swap take 264 s instead of 220
    keep_crowd = 2
    keep_crowd_range = 2.0
    # [rad] in such a crowd on open ground, farther than `roundabout_goal` [m] from the
    # goal, the target turns this far right about the robot: every robot of a crowd that
    # converges on one point turns the same way and the crowd circles the point as one
    # roundabout instead of packing it (the 64-robot swap: 220 s -> 146 s; 0.5 rad 163 s,
    # 0.65 150-158 s, 0.95 158-165 s)
    roundabout = 0.8
    roundabout_goal = 3.0
    # [s] ... the turn grows from 0 to `roundabout` over this while the robot is crowded
    # and shrinks back over `roundabout_fall_s` once it is not (`_crowd_turn`): `_crowded`
    # flickers from pulse to pulse as tracks come and go, and a full 0.8 rad step each time
    # made the robot pivot on one wheel (the fuzzy controller's critical angle is 0.6 rad)
    roundabout_rise_s = 1.0
    roundabout_fall_s = 3.0
    # [s] the traffic rule's pass-on-the-right share (`_vtpc_params`) only with a moving
    # echo tracked this recently: slaloms 3401 and 3407 (a robot alone, held at a wall end
    # and backed off) reach with it, 57 -> 59 of 63 tuning slaloms, 56 -> 55 of 60 others
    yield_met_s = 10.0
    keep_right = 0.6  # [m] target offset while something comes at the robot from ahead
    ahead_range = 4.0  # [m]
    ahead_angle = 0.8  # [rad]

    def __init__(self, task: Task) -> None:
        self.goal = np.array(task.goal, dtype=float)
        self.sonar_poses = np.array(task.sonar_poses, dtype=float).reshape(-1, 3)
        self.max_range = float(task.sonar_range)
        self.tol = float(task.goal_tolerance)
        self.params = vtpc_params(task)
        self.controller = fuzzy.FuzzyController(task.max_wheel_speed)
        self.traffic, self.yield_params = traffic_rule(task, self.params)
        self.route = SonarRoute(
            task.start,
            task.goal,
            task.radius,
            self.sonar_poses,
            self.max_range,
            beam_width=beam_width(task),
            transient_scans=round(self.transient_s / (task.dt * self.map_every)),
            transient_hold=round(self.transient_hold_s / (task.dt * self.map_every)),
            bounds=task.bounds,
            unknown_weight=self.unknown_weight,
            forget_young=round(self.forget_young_s / (task.dt * self.map_every)),
            forget_wait=round(self.forget_wait_s / (task.dt * self.map_every)),
            stuck_scans=round(self.stuck_s / (task.dt * self.map_every)),
            stuck_drop=self.stuck_drop,
            moved_keep=round(self.moved_s / (task.dt * self.map_every)),
            unhit_scans=round(self.unhit_s / (task.dt * self.map_every)),
            exact=self.exact_walls,
            sure_range=self.sure_range,
            sight_wide=self.target_wide,
            near=self.near_margin,
            hard_transient=task.radius - self.route_squeeze,
            edge_cells=self.edge_cells,
            edge_wait=round(self.edge_wait_s / (task.dt * self.map_every)),
        )

        self.avoid_walled = avoid.AvoidParams()
        self._near: dict[int, int] = {}  # track id -> pulses within `avoid_keep` in a row
        self.avoid_open = dataclasses.replace(self.avoid_walled, keep=self.avoid_keep)
        self.tracker = tracks.EchoTracker(task.dt)
        self.empty = freespace.EmptySpace(self.sonar_poses, self.max_range, beam_width(task))
        self.radius, self.wheel_base, self.dt = task.radius, task.wheel_base, task.dt
        self.vmax = task.max_wheel_speed
        self.accel = (
            (math.inf, math.inf, math.inf)
            if task.dynamics == "kinematic"
            else (task.max_accel, task.max_decel, task.max_rot_accel)
        )
        self._last: tuple[float, float, float] | None = None  # the last pulse's pose
        self._pulse = -1
        self.escapes = 0  # pulses at which the moving-echo layer changed the command
        self.guards = 0  # pulses at which `_guard` turned VTPC's way-point
        self.plans = 0  # VTPC iterations so far: one a pulse (Table III's count)
        self._escape: tuple[float, float] | None = None  # the last escape, while it lasts
        self._met: int | None = None  # pulse of the last confirmed moving track
        self._crowd = 0.0  # [-] the roundabout's share of its turn, 0..1 (`_crowd_turn`)
        self._sent = 0.0  # [m/s] the linear speed this planner sent last pulse

    def _velocity(self, pose: np.ndarray) -> tuple[float, float]:
        """(v [m/s], ω [rad/s]) over the last pulse, from the odometry (plain floats: the
        same arithmetic as on the (2,) arrays, without an array per term)."""
        x, y, th = pose.tolist()
        last, self._last = self._last, (x, y, th)
        if last is None:
            return 0.0, 0.0
        lx, ly, lth = last
        v = ((x - lx) * math.cos(lth) + (y - ly) * math.sin(lth)) / self.dt
        w = math.remainder(th - lth, math.tau) / self.dt
        return v, w

    def _to_goal(self, pos: np.ndarray) -> float:
        """[m] from `pos` (2,) to the goal."""
        gx, gy = self.goal.tolist()
        x, y = pos.tolist()
        return math.hypot(gx - x, gy - y)

    def _met_lately(self, memory_s: float) -> bool:
        """Whether some moving echo was tracked (confirmed) within the last `memory_s` [s]."""
        return self._met is not None and (self._pulse - self._met) * self.dt <= memory_s

    def _vtpc_params(self, rule: traffic.TrafficRule | None) -> vtpc.VtpcParams:
        """What VTPC plans with: the pass-on-the-right share while the traffic rule yields
        and a moving echo was tracked within `yield_met_s` — passing right is for robots
        meeting robots, and a robot alone that backed off a wall end went on pushed round
        it, its way-point flipping between the share's side and the target's."""
        if rule is not None and rule.yielding and self._met_lately(self.yield_met_s):
            return self.yield_params
        return self.params

    def _lane_on(self) -> bool:
        """Whether the standing keep-right lane (SonarRoute.lane) applies this pulse: some
        moving echo was tracked within `lane_memory_s`."""
        return self.lane_offset > 0.0 and self._met_lately(self.lane_memory_s)

    def _keep_right(
        self, pose: np.ndarray, target: np.ndarray, live: list[tracks.Track]
    ) -> np.ndarray:
        """The target moved `keep_right` [m] to the robot's right while a moving echo comes
        at it from ahead (within ±`ahead_angle` of the heading and `ahead_range` [m]): two
        robots that meet head-on both keep right and pass left shoulder to left shoulder."""
        c, s = math.cos(pose[2]), math.sin(pose[2])
        for t in live:
            if t.seen < tracks.CONFIRMED or t.missed:
                continue
            d = t.near - pose[:2]
            dist = math.hypot(*d)
            if not 0.0 < dist < self.ahead_range:
                continue
            bx, by = c * d[0] + s * d[1], c * d[1] - s * d[0]
            if bx <= 0.0 or abs(math.atan2(by, bx)) > self.ahead_angle:
                continue
            if float(t.vel @ d) / dist > -0.1:  # not coming at the robot
                continue
            return target + self.keep_right * np.array([s, -c])
        return target

    def _guard(self, pos: np.ndarray, target: np.ndarray, res: vtpc.PlanResult) -> vtpc.PlanResult:
        """VTPC's result with its way-point turned towards the route's `target` until the
        straight way to it crosses no wall's hard cover (`SonarRoute.turned_into_sight`),
        when the way to VTPC's own way-point does and the way to the target does not.
        VTPC's repulsion grows as 1/Rob², the attraction of a target 0.7 m ahead is only
        k·Ra = 3.5: between two walls the nearer one's echoes outweigh the target and the
        way-point lands in the other wall. A way-point whose way is open stands, whatever
        it was pushed away from."""
        here = (float(pos[0]), float(pos[1]))
        if self.route.in_sight(here, res.waypoint) or not self.route.in_sight(here, target):
            return res
        wp = self.route.turned_into_sight(pos, res.waypoint, target)
        if wp is None:
            return res
        self.guards += 1
        return dataclasses.replace(res, waypoint=wp)

    def _crowded(self, pose: np.ndarray, live: list[tracks.Track]) -> bool:
        """Whether more than `keep_crowd` confirmed tracks seen this pulse lie within
        `keep_crowd_range` [m] of the robot's disc (by their nearest echo)."""
        x, y = float(pose[0]), float(pose[1])
        reach = self.keep_crowd_range + self.radius
        crowd = 0
        for t in live:
            if not t.missed and t.seen >= tracks.CONFIRMED:
                crowd += math.hypot(x - float(t.near[0]), y - float(t.near[1])) < reach
        return crowd > self.keep_crowd

    def _lingering(self, pose: np.ndarray, live: list[tracks.Track], crowded: bool) -> bool:
        """Whether some track has stayed within `avoid_keep` of the robot's disc for
        `keep_linger_s` or longer (counted per track id, pulse by pulse), and the robot is
        not `crowded` (`_crowded`; the counts go on in a crowd, only the answer is no)."""
        x, y = float(pose[0]), float(pose[1])
        near: dict[int, int] = {}
        for t in live:
            if t.missed:
                continue
            gap = math.hypot(x - float(t.near[0]), y - float(t.near[1])) - self.radius
            if gap < self.avoid_keep:
                near[t.id] = self._near.get(t.id, 0) + 1
        self._near = near
        if crowded:
            return False
        return any(n * self.dt >= self.keep_linger_s for n in near.values())

    def _open_ground(self, pose: np.ndarray) -> bool:
        """Whether the robot's own grid shows no walls either side (`SonarRoute.walled`);
        never without a route (no map)."""
        return self.use_route and not self.route.walled(pose)

    def _avoid_params(self, pose: np.ndarray, linger: bool) -> avoid.AvoidParams:
        """The escape's parameters: with `avoid_keep` on open ground while a track lingers
        near (`linger`, this pulse's `_lingering`), the defaults otherwise (between walls,
        or with no map)."""
        if linger and self._open_ground(pose):
            return self.avoid_open
        return self.avoid_walled

    def _crowd_turn(self, crowded: bool) -> float:
        """[rad] This pulse's roundabout turn: `roundabout` times a share that rises by
        dt / `roundabout_rise_s` at each `crowded` pulse and falls by dt / `roundabout_fall_s`
        at each other one, within 0..1."""
        if crowded:
            self._crowd = min(1.0, self._crowd + self.dt / self.roundabout_rise_s)
        else:
            self._crowd = max(0.0, self._crowd - self.dt / self.roundabout_fall_s)
        return self.roundabout * self._crowd

    def _roundabout(
        self, pose: np.ndarray, target: np.ndarray, to_goal: float, turn: float | None = None
    ) -> np.ndarray:
        """`target` (2,) turned `turn` [rad] (default `roundabout`) clockwise about the
        robot, on open ground farther than `roundabout_goal` from the goal. Keep right for a
        crowd: robots converging on one point pass it all turning the same way."""
        turn = self.roundabout if turn is None else turn
        if turn == 0.0 or to_goal <= self.roundabout_goal:
            return target
        if not self._open_ground(pose):
            return target
        x, y = float(pose[0]), float(pose[1])
        dx, dy = float(target[0]) - x, float(target[1]) - y
        c, s = math.cos(turn), math.sin(turn)
        return np.array((x + c * dx + s * dy, y - s * dx + c * dy))

    def _final_turn(self, pose: np.ndarray, vr: float, vl: float) -> tuple[float, float]:
        """Within `final_radius` of the goal and facing more than `final_angle` away from
        it, turn in place towards it instead. The fuzzy controller pivots on one wheel for a
        large heading error, which moves the centre round a circle of half the wheel base:
        a goal that lies inside that circle (tolerance 1 cm in a circle swap) is orbited
        for ever."""
        x, y, th = np.asarray(pose, dtype=float).reshape(3).tolist()
        gx, gy = self.goal.tolist()
        dx, dy = gx - x, gy - y
        if math.hypot(dx, dy) > self.final_radius:
            return vr, vl
        err = math.remainder(math.atan2(dy, dx) - th, math.tau)
        if abs(err) <= self.final_angle:
            return vr, vl
        # [m/s] wheel speed of a turn at most 2 rad/s, slower as the error closes
        w = math.copysign(min(abs(err), 2.0) * 0.5 * self.wheel_base, err)
        return w, -w

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        pose = np.asarray(pose, dtype=float).reshape(3)
        pos = pose[:2]
        to_goal = self._to_goal(pos)
        current = self._velocity(pose)
        self._pulse += 1
        r = np.asarray(ranges, dtype=float)
        moving = self.empty.moving(pose, r)
        fresh = moving[r < self.max_range]  # (E,) which of this pulse's echoes move
        target: np.ndarray | None = None
        if self.use_route:
            if self._pulse % self.map_every == 0:
                self.route.update(pose, ranges, ~moving)
            else:
                self.route.follow(pose)
            target = self.route.waypoint(
                pos, self.route_lookahead, self.route_keep, self.target_in_sight, self.route_aim
            )
        points = vtpc.echo_points(pose, r, self.sonar_poses, self.max_range)
        live = self.tracker.update(points[fresh], pos) if self.use_tracks else []
        if any(t.seen >= tracks.CONFIRMED for t in live):
            self._met = self._pulse
        crowded = self._crowded(pose, live)
        linger = self.avoid_keep > 0.0 and self._lingering(pose, live, crowded)
        if target is not None and self._lane_on():
            fade = min(max((to_goal - self.tol) / self.lane_fade, 0.0), 1.0)
            target = self.route.lane(pos, target, self.lane_offset * fade)
        routed = target is not None
        if target is None:
            target = self.goal
        target = self._keep_right(pose, target, live)
        turn = self._crowd_turn(crowded)
        if turn > 0.0:
            target = self._roundabout(pose, target, to_goal, turn)
        rule = self.traffic if self.use_traffic else None
        params = self._vtpc_params(rule)
        res = vtpc.plan(pose, target, ranges, self.sonar_poses, self.max_range, params)
        self.plans += 1
        if self.guard_waypoint and routed:
            res = self._guard(pos, target, res)
        if to_goal <= self.tol:
            return 0.0, 0.0, res
        vr, vl = self.controller.control(pose, res.waypoint)
        vr, vl = self._final_turn(pose, vr, vl)
        if rule is not None:
            side = points[fresh] if self.side_moving else None
            stall = self._sent > self.stall_speed and current[0] < 0.5 * self.stall_speed
            vr, vl = rule.apply(pose, res.points, vr, vl, side, self.side_moving and stall)
        danger = avoid.threats(live, pos)
        if danger:
            nr, nl = avoid.choose(
                pose,
                vr,
                vl,
                current,
                danger,
                points[~fresh],
                self.radius,
                self.wheel_base,
                self.vmax,
                self.accel,
                self._avoid_params(pose, linger),
                last=self._escape,
            )
            if (nr, nl) != (vr, vl):
                self.escapes += 1
                vr, vl = nr, nl
                self._escape = (nr, nl)
            else:
                self._escape = None
        else:
            self._escape = None
        if self.use_close and self.use_tracks:
            vr, vl = close.brake(pose, vr, vl, live, self.radius, self.accel[1], self.dt)
        if self.use_touch and self.use_tracks:
            vr, vl = close.touch(
                pose, vr, vl, points[fresh], self.radius, current[0], self.accel[1]
            )
        self._sent = 0.5 * (vr + vl)
        return vr, vl, res


# Ablations: the stack with one layer off (README, "The default stack, layer by layer").
@register("vtpc-nav-no-route")
class NoRoute(NavPlanner):
    name = "vtpc-nav-no-route"
    use_route = False


@register("vtpc-nav-no-tracks")
class NoTracks(NavPlanner):
    name = "vtpc-nav-no-tracks"
    use_tracks = False


@register("vtpc-nav-no-traffic")
class NoTraffic(NavPlanner):
    name = "vtpc-nav-no-traffic"
    use_traffic = False


@register("vtpc-nav-no-governor")
class NoGovernor(NavPlanner):
    name = "vtpc-nav-no-governor"
    governed = False
