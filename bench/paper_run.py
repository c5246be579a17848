"""The paper's run without ROS: mpc3_sim's SimWorld driven by mpc3_differential's 3-OOD, stepped like the nodes.

One control step mirrors the lockstep of sim_node and differential_node: the sim's joint state (stamp t_n) goes
to `Drivetrain.step(track velocities, motor command, t_n - t_{n-1})` (dt = 0 on the first step, which starts
from the drive joints' efforts at t = 0, the load the settled robot was held with, as the node does), and the
torques it returns are applied for the physics substeps of that control step. The drivetrain is
built with `make_drivetrain` from the values of config/params/differential.yaml (the node's parameter names),
the motor command is the paper's 120 rpm on the input shaft from t = 0.

    from paper_run import paper_run
    result = paper_run(30.0)                     # whole paper network, default WorldSettings, control = physics
    result.rows[:, COL_S], result.track_speeds   # arc length (m), track surface speeds (m/s) per control step

Importable from tests and other benchmarks (it puts src/mpc3_common, src/mpc3_sim and src/mpc3_differential on
sys.path when they are not installed).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
for _pkg in ("mpc3_common", "mpc3_sim", "mpc3_differential"):
    _src = str(REPO / "src" / _pkg)
    if _src not in sys.path:
        sys.path.insert(0, _src)

from mpc3_common.config import ConfigError, load_network, load_robot  # noqa: E402
from mpc3_common.config.overrides import parse_override, robot_with_overrides  # noqa: E402
from mpc3_common.config.robot import RobotConfig  # noqa: E402
from mpc3_common.geometry import PipeNetwork  # noqa: E402
from mpc3_common.interfaces import MODULE_SLIDE_JOINTS  # noqa: E402
from mpc3_common.kinematics import roller_heading, theoretical_track_speeds  # noqa: E402
from mpc3_differential.drivetrains import Drivetrain, make_drivetrain  # noqa: E402
from mpc3_differential.params import SPECS, check, drivetrain_params  # noqa: E402
from mpc3_monitor.sections import Orientation, window_orientation  # noqa: E402
from mpc3_sim.robot_model import MODULES, yawed_rollers  # noqa: E402
from mpc3_sim.sim_messages import quaternion_matrix  # noqa: E402
from mpc3_sim.world import WALL_CONTACTS, SimWorld, WorldSettings  # noqa: E402

PAPER_INPUT_SPEED = 4.0 * math.pi              # rad/s, 120 rpm on the input shaft
V_MEAN = 12.0 * 2.0 * math.pi / 60.0 * 0.04    # m/s, 50.27 mm/s: 12 rpm on 40 mm sprockets
DIFFERENTIAL_PARAMS = REPO / "config" / "params" / "differential.yaml"
# columns of PaperRunResult.rows
COL_T, COL_S, COL_OFFSET, COL_SECTION = 0, 1, 2, 3
COL_SPEEDS = slice(4, 7)
COL_MU = 7                                     # rad, orientation measured from the body pose
# what traversal_faults calls wedging or falling (the shipped runs: body speed 0.93-1.08 v over any 0.5 s, every
# track at 0.52 v or faster, 1.5 mm of slide-back at the start, traversal within 4 % of D_R / v)
FAULT_WINDOW = 0.5         # s of sim time: speeds are judged as means over this (a one-step contact glitch is none)
MAX_AHEAD = 1.25           # x V_MEAN: a body faster than this is falling down the pipe
MAX_SLIDE_BACK = 0.02      # m
MAX_OFFSET = 0.03          # m, body centre from the centreline
MAX_SLOW = 1.15            # traversal time / (D_R / v): slower than this is wedging

__all__ = ["COL_MU", "COL_S", "COL_SPEEDS", "ROBOT_YAML", "V_MEAN", "WALL_CONTACTS", "ConfigError", "PaperRunResult",
           "SimWorld", "WorldSettings", "body_heading_error", "differential_values", "front_caster_needed",
           "front_caster_yaws", "kim_errors", "largest_turn", "make_paper_drivetrain", "paper_network",
           "paper_robot", "paper_run", "section_mu", "steady_section_speeds", "theoretical_track_speeds",
           "traversal_faults"]


def differential_values(path: Path = DIFFERENTIAL_PARAMS, **overrides: Any) -> dict[str, Any]:
    """The differential node's parameter values: its defaults, then the params file, then `overrides`."""
    values: dict[str, Any] = {spec.name: spec.default for spec in SPECS}
    doc = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    values.update(doc.get("mpc3_differential", {}).get("ros__parameters", {}))
    values.update(overrides)
    for name, value in values.items():
        reason = check(name, value)
        if reason:
            raise ValueError(f"{path}: {name}: {reason}")
    return values


def make_paper_drivetrain(values: dict[str, Any] | None = None) -> Drivetrain:
    """The drivetrain the node builds from `values` (default: config/params/differential.yaml)."""
    v = differential_values() if values is None else values
    return make_drivetrain(str(v["drivetrain"]), drivetrain_params(v))


ROBOT_YAML = REPO / "config" / "robot.yaml"


def paper_robot(overrides: Sequence[str] = ()) -> RobotConfig:
    """config/robot.yaml, with `overrides` ("module.track.lateral_friction_ratio=0.2": a dotted key under `robot`
    and a YAML value; `null` removes an optional part) applied before validation."""
    if not overrides:
        return load_robot(ROBOT_YAML)
    return robot_with_overrides(ROBOT_YAML, dict(parse_override(item) for item in overrides))[0]


def paper_network(name: str = "paper") -> PipeNetwork:
    return PipeNetwork.from_config(load_network(REPO / "config" / "networks" / f"{name}.yaml"))


@dataclass
class PaperRunResult:
    mu_deg: float
    sim_time: float          # s of simulated time
    wall_time: float         # s of wall-clock time for the stepping loop (not counting the `each` callback)
    physics_steps: int
    control_steps: int
    rows: np.ndarray         # (control steps, 8): t, s, offset, section, track speeds A/B/C (m/s), mu (rad)
    finished: bool           # the body left the far end of the network
    stopped: bool            # reached stop_s
    command_time: float = 0.0  # s of sim time when the motor command started

    @property
    def track_speeds(self) -> np.ndarray:
        return self.rows[:, COL_SPEEDS]

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0.0 else math.inf


def paper_run(mu_deg: float, *, robot: RobotConfig | None = None, network: PipeNetwork | None = None,
              settings: WorldSettings | None = None, control_rate_hz: float | None = None,
              drivetrain: Drivetrain | None = None, command: float = PAPER_INPUT_SPEED,
              stop_s: float | None = None, max_time: float = 90.0, start_s: float | None = None,
              command_time: float = 0.0,
              each: Callable[[SimWorld, np.ndarray], None] | None = None) -> PaperRunResult:
    """Run the robot at orientation `mu_deg` through `network` until it leaves it, passes `stop_s` (m of arc
    length) or `max_time` (s of sim time), inserted with its centre at `start_s` (default: half its length from the
    start, as the sim node inserts it). The motor is commanded 0 until `command_time` s of sim time, then `command`
    (a start by hand: the nodes up first, the command later). `control_rate_hz` (default: the physics rate) must
    divide the physics rate. `each(world, torques)` is called after every control step (diagnostics); its time is
    left out of `wall_time`."""
    robot = paper_robot() if robot is None else robot
    network = paper_network() if network is None else network
    settings = WorldSettings() if settings is None else settings
    rate = settings.physics_rate_hz if control_rate_hz is None else float(control_rate_hz)
    substeps = round(settings.physics_rate_hz / rate)
    if substeps < 1 or abs(substeps * rate - settings.physics_rate_hz) > 1e-9 * settings.physics_rate_hz:
        raise ValueError(f"control rate {rate} Hz must divide the physics rate {settings.physics_rate_hz} Hz")
    dtrain = make_paper_drivetrain() if drivetrain is None else drivetrain
    rows: list[tuple[float, ...]] = []
    finished = stopped = False
    last_stamp: float | None = None
    with SimWorld(robot, network, mu_deg, settings, start_s=start_s) as world:
        wall0 = time.perf_counter()
        probe_time = 0.0                  # spent in `each`: diagnostics, not counted as stepping time
        while world.time < max_time:
            stamp = world.time
            js = world.joint_state()
            w = js.velocity[:3]
            if last_stamp is None:
                dtrain.start_from_load(js.effort[:3])   # as the differential node does at a start
            torques = dtrain.step(w, command if stamp >= command_time - 1e-12 else 0.0,
                                  0.0 if last_stamp is None else stamp - last_stamp)
            last_stamp = stamp
            world.step(torques, substeps)
            pr = world.progress()
            v = world.track_speeds()
            rows.append((world.time, pr.s, pr.offset, float(pr.section_index), v[0], v[1], v[2], pr.mu))
            if each is not None:
                probe0 = time.perf_counter()
                each(world, torques)
                probe_time += time.perf_counter() - probe0
            if pr.finished:
                finished = True
                break
            if stop_s is not None and pr.s > stop_s:
                stopped = True
                break
        wall = time.perf_counter() - wall0 - probe_time
        return PaperRunResult(mu_deg, world.time, wall, world.step_count, len(rows), np.array(rows),
                              finished, stopped, command_time)


def traversal_faults(result: PaperRunResult, network: PipeNetwork, half_length: float) -> list[str]:
    """What went wrong on the way, as sentences (none: the robot passed without wedging or falling): stuck or too
    slow (wedging), slid back, left the centreline, the body ran ahead of its tracks (falling) or a track ran
    backwards (the open differential's one-output failure), speeds as means over FAULT_WINDOW s."""
    rows = result.rows
    t, s = rows[:, COL_T], rows[:, COL_S]
    faults = []
    if not (result.finished or result.stopped):
        faults.append(f"stuck at s = {s[-1]:.3f} m after {t[-1]:.1f} s")
    elif result.finished:
        limit = result.command_time + MAX_SLOW * (network.length - half_length) / V_MEAN
        if t[-1] > limit:
            faults.append(f"took {t[-1]:.1f} s, more than {MAX_SLOW:g} x D_R / v = {limit:.1f} s (wedging)")
    back = np.maximum.accumulate(s) - s
    if back.max() > MAX_SLIDE_BACK:
        k = int(back.argmax())
        faults.append(f"slid back {back[k] * 1e3:.0f} mm by t = {t[k]:.1f} s")
    offset = rows[:, COL_OFFSET]
    if offset.max() > MAX_OFFSET:
        k = int(offset.argmax())
        faults.append(f"the body centre left the centreline by {offset[k] * 1e3:.0f} mm at t = {t[k]:.1f} s")
    n = int(np.searchsorted(t, t[0] + FAULT_WINDOW))
    driven = t[:-n] >= result.command_time - 1e-9 if n > 0 else np.zeros(0, dtype=bool)   # windows under command
    if 0 < n < len(t) and driven.any():
        body = np.where(driven, (s[n:] - s[:-n]) / (t[n:] - t[:-n]) / V_MEAN, 0.0)
        if body.max() > MAX_AHEAD:
            k = int(body.argmax())
            faults.append(f"fell: the body ran at {body[k]:.2f} v over {FAULT_WINDOW:g} s from t = {t[k]:.1f} s "
                          f"(s = {s[k]:.3f} m)")
        cum = np.vstack((np.zeros(3), np.cumsum(result.track_speeds, axis=0)))
        track = (cum[n:] - cum[:-n]) / n / V_MEAN     # row k: the mean over control steps k .. k + n - 1
        track = np.where(driven[:, None], track[:len(driven)], np.inf)  # before the command: not judged
        for i, letter in enumerate("ABC"):
            if track[:, i].min() < 0.0:
                k = int(track[:, i].argmin())
                faults.append(f"track {letter} ran backwards: {track[k, i]:.2f} v over {FAULT_WINDOW:g} s from "
                              f"t = {t[k]:.1f} s (s = {s[k]:.3f} m)")
    return faults


def body_heading_error(world: SimWorld) -> tuple[float, float]:
    """rad, the body's x axis off the centreline tangent at its arc length: the components along the local
    frame's n and b (in a bend curving toward n, a negative n component is a heading lagging behind the bend)."""
    pr = world.progress()
    rot = quaternion_matrix(world.body_state().orientation_xyzw)
    f = world.network.frame_at(pr.s)
    return float(rot[:, 0] @ f.normal), float(rot[:, 0] @ f.binormal)


def front_caster_yaws(world: SimWorld) -> np.ndarray:
    """(3,) rad, the yaw of each track's front caster roller (NaN without casters)."""
    yawed = yawed_rollers(world.robot)
    if not yawed:
        return np.full(3, np.nan)
    js = world.joint_state()
    front = yawed[-1]
    return np.array([js.position[js.names.index(m.roller_yaw(front))] for m in MODULES])


def front_caster_needed(world: SimWorld, mu: float, s: float) -> np.ndarray:
    """(3,) rad, the front caster yaw that rolls each track along its path at orientation mu and arc length s
    (kinematics.roller_heading; 0 in a straight)."""
    x = world.robot.module.track.roller_offsets()[-1]
    sec = world.network.sections[world.network.section_index(min(max(s, 0.0), world.network.length))]
    if sec.kind != "bend":
        return np.zeros(3)
    return roller_heading(sec.radius, world.network.inner_radius, mu, x, sec.plane)


def module_loads(world: SimWorld) -> tuple[np.ndarray, np.ndarray]:
    """((3,) m, (3,) N): each module's spring compression and its track's normal force on the wall."""
    js = world.joint_state()
    squeeze = np.array([js.position[js.names.index(name)] for name in MODULE_SLIDE_JOINTS])
    return squeeze, np.array([c.normal_force for c in world.contacts()])


def kim_errors(result: PaperRunResult, network: PipeNetwork, half_length: float, measured: bool = False,
               rigid_row: tuple[Sequence[float], float] | None = None
               ) -> list[tuple[int, str, np.ndarray, np.ndarray, np.ndarray]]:
    """Per steady section: (index, kind, measured (3,), Kim et al. theory (3,), error %). Theory with the
    commanded mu and v = 50.27 mm/s, or (`measured`) sample by sample with the measured mu (the robot may roll)
    and v = the mean of the three track speeds (the paper's own theory uses the robot's measured speed).
    `rigid_row` = (roller offsets, radius): the bends' theory is that of rigid rows of rollers
    (kinematics.rigid_row_track_speeds) instead of Kim's law."""
    out = []
    s = result.rows[:, COL_S]
    for idx, kind, meas, lo, hi in steady_section_speeds(result, network, half_length):
        if measured:
            sel = (s > lo) & (s < hi)
            rows = result.rows[sel]
            theo = np.mean([theoretical_track_speeds(network, row[COL_S], row[COL_MU], row[COL_SPEEDS].mean(),
                                                     rigid_row) for row in rows], axis=0)
        else:
            theo = theoretical_track_speeds(network, 0.5 * (lo + hi), math.radians(result.mu_deg), V_MEAN,
                                            rigid_row)
        out.append((idx, kind, meas, theo, 100.0 * (meas - theo) / theo))
    return out


def largest_turn(s: np.ndarray, angle: np.ndarray, lo: float, hi: float, span: float = 0.05
                 ) -> tuple[float, float] | None:
    """(change, s at its start): the largest change of `angle` (rad, one sample per control step at arc lengths
    `s`) over any `span` m of travel inside (lo, hi), signed; None with fewer than two samples there. A body
    that turns by tens of mrad inside a bend's steady part is not steady there: the mu = 60 elbow's out-of-plane
    yaw (docs/model.md, "The mu = 60 elbow: a soft yaw that snaps inside the bend")."""
    sel = (s > lo) & (s < hi)
    ss, aa = s[sel], angle[sel]
    if len(ss) < 2:
        return None
    ends = np.clip(np.searchsorted(ss, ss + span, side="right") - 1, 0, len(ss) - 1)
    change = aa[ends] - aa
    k = int(np.argmax(np.abs(change)))
    return float(change[k]), float(ss[k])


def _section_orientation(result: PaperRunResult, lo: float, hi: float) -> Orientation:
    """The measured orientation while the body centre is in (lo, hi), every control step weighed alike."""
    s = result.rows[:, COL_S]
    return window_orientation((s > lo) & (s < hi), np.ones(s.shape), result.rows[:, COL_MU])


def section_mu(result: PaperRunResult, lo: float, hi: float) -> float:
    """deg, circular mean of the measured orientation while the body centre is in (lo, hi)."""
    return math.degrees(_section_orientation(result, lo, hi).mean)


def section_roll(result: PaperRunResult, lo: float, hi: float) -> float:
    """deg, how far the measured orientation turned while the body centre went from lo to hi; 0 with no sample."""
    roll = _section_orientation(result, lo, hi).roll
    return 0.0 if math.isnan(roll) else math.degrees(roll)


def steady_section_speeds(result: PaperRunResult, network: PipeNetwork, half_length: float,
                          start_skip: float = 0.05) -> list[tuple[int, str, np.ndarray, float, float]]:
    """Per section with at least 10 samples while the robot is fully inside it (body centre farther than
    `half_length` from both ends; the first section also skips `start_skip` m of start-up):
    (index, kind, mean track speeds (3,) in m/s, lo, hi) with lo..hi the arc-length window used."""
    s = result.rows[:, COL_S]
    out = []
    for sec in network.sections:
        lo = sec.s_start + half_length + (start_skip if sec.index == 0 else 0.0)
        hi = sec.s_end - half_length
        sel = (s > lo) & (s < hi)
        if sel.sum() < 10:
            continue
        out.append((sec.index, sec.kind, result.track_speeds[sel].mean(axis=0), lo, hi))
    return out
