"""The validation matrix (`make validate`): every case, every ensemble member, judged per track and per section.

Each run is the pure physics stepped like the nodes (bench/paper_run.py: SimWorld and the 3-OOD at the shipped
rates, the runner's start: 120 rpm from t = 0). A case is a network and an orientation; its ensemble members are
inserted 0.1 deg and 0.1 mm apart (mu + d_mu, centre at L/2 + d_s). A member passes when the robot traverses the
whole network without a traversal fault (paper_run.traversal_faults) and, over each section's steady part:
- every track's mean speed is within 1 % of v = 50.27 mm/s in every straight,
- within 1.5 % of the band between Kim et al.'s law and the rigid-row law in every bend (both at the commanded mu
  and v: a speed between the two laws is no error; beyond them, the distance to the nearer one counts),
- and the orientation measured from the body pose, averaged over each bend, within 2 deg of the commanded one.
A case passes when every member passes. Writes docs/validation.md (generated) and prints the summary.

    python bench/validation_matrix.py [--jobs 2] [--members 5] [--quick] [--out docs/validation.md]
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from paper_run import (
    REPO,
    V_MEAN,
    WALL_CONTACTS,
    WorldSettings,
    paper_network,
    paper_robot,
    paper_run,
    section_mu,
    steady_section_speeds,
    theoretical_track_speeds,
    traversal_faults,
)

from mpc3_common.kinematics import angle_difference_deg, contact_band_error

STRAIGHT_TOL, BEND_TOL, MU_TOL_DEG = 1.0, 1.5, 2.0      # %, %, deg
MU_STEP, MEMBER_MU_STEP, MEMBER_S_STEP = 15.0, 0.1, 1e-4  # deg, deg, m
CONTROL_RATE = 30.0                                     # Hz, config/params/sim.yaml
TRACKS = "ABC"
RUNNER, BY_HAND = "runner", "by hand"
BY_HAND_DELAYS = (1.0, 5.0)                             # s of sim time before the command, over the members
# (network file stem, orientations in deg, start): the paper network at every 15 deg from the runner's start and
# every 30 deg by hand; networks of our own at three orientations, none of them tuned on
CASES: tuple[tuple[str, tuple[float, ...], str], ...] = (
    ("paper", tuple(MU_STEP * k for k in range(24)), RUNNER),
    ("paper", tuple(2 * MU_STEP * k for k in range(12)), BY_HAND),
    ("short_radius_elbow", (0.0, 45.0, 100.0), RUNNER),
    ("wide_s_bend_horizontal", (0.0, 45.0, 100.0), RUNNER),
    ("inclined_u_bend", (0.0, 45.0, 100.0), RUNNER),
    ("chain_3d", (0.0, 45.0, 100.0), RUNNER),
)


@dataclass(frozen=True)
class Member:
    network: str
    mu_deg: float          # the case's orientation
    index: int             # 0 .. members - 1
    d_mu: float            # deg added to the insertion orientation
    d_s: float             # m added to the insertion arc length
    start: str = RUNNER    # RUNNER: 120 rpm from t = 0; BY_HAND: 0 until command_time, then 120 rpm
    command_time: float = 0.0
    world: tuple[tuple[str, object], ...] = ()   # WorldSettings fields other than the defaults (--wall-contact ...)

    @property
    def case(self) -> str:
        return f"{self.network} mu={self.mu_deg:g}" + (" by hand" if self.start == BY_HAND else "")


@dataclass
class SectionVerdict:
    index: int
    kind: str
    measured: np.ndarray          # (3,) m/s
    kim: np.ndarray               # (3,) m/s
    rigid: np.ndarray             # (3,) m/s (= kim in a straight)
    mu_deg: float                 # mean measured orientation over the steady window

    @property
    def error_kim(self) -> np.ndarray:
        return 100.0 * (self.measured - self.kim) / self.kim

    @property
    def error_rigid(self) -> np.ndarray:
        return 100.0 * (self.measured - self.rigid) / self.rigid

    @property
    def error_band(self) -> np.ndarray:
        return contact_band_error(self.measured, self.kim, self.rigid)

    @property
    def worst_track(self) -> int:
        return int(np.argmax(np.abs(self.error_band)))

    def mu_drift(self, commanded_deg: float) -> float:
        return angle_difference_deg(self.mu_deg, commanded_deg)

    def passes(self, commanded_deg: float) -> bool:
        tol = STRAIGHT_TOL if self.kind == "straight" else BEND_TOL
        ok = bool(np.all(np.abs(self.error_band) <= tol))
        return ok and (self.kind == "straight" or abs(self.mu_drift(commanded_deg)) <= MU_TOL_DEG)


@dataclass
class MemberResult:
    member: Member
    faults: list[str]
    sections: list[SectionVerdict] = field(default_factory=list)
    sim_time: float = 0.0
    wall_time: float = 0.0

    @property
    def passed(self) -> bool:
        return not self.faults and all(s.passes(self.member.mu_deg) for s in self.sections)


def members_of(network: str, mu_deg: float, count: int, start: str = RUNNER,
               world: tuple[tuple[str, object], ...] = ()) -> list[Member]:
    """`count` members spread symmetrically about the nominal insertion (the middle one is the nominal run); by
    hand, their commands come BY_HAND_DELAYS[0] to [1] s after the start, evenly spread."""
    half = (count - 1) / 2.0
    lo, hi = BY_HAND_DELAYS
    return [Member(network, mu_deg, k, MEMBER_MU_STEP * (k - half) / max(half, 1.0),
                   MEMBER_S_STEP * (k - half) / max(half, 1.0), start,
                   lo + (hi - lo) * k / max(count - 1, 1) if start == BY_HAND else 0.0, world)
            for k in range(count)]


def run_member(member: Member) -> MemberResult:
    robot = paper_robot()
    network = paper_network(member.network)
    half = robot.body.length / 2.0
    res = paper_run(member.mu_deg + member.d_mu, robot=robot, network=network, control_rate_hz=CONTROL_RATE,
                    settings=WorldSettings(**dict(member.world)),
                    max_time=member.command_time + 1.3 * network.length / V_MEAN + 10.0, start_s=half + member.d_s,
                    command_time=member.command_time)
    out = MemberResult(member, traversal_faults(res, network, half), sim_time=res.sim_time,
                       wall_time=res.wall_time)
    mu = math.radians(member.mu_deg)
    row = robot.module.track.rigid_row()
    for idx, kind, measured, lo, hi in steady_section_speeds(res, network, half):
        mid = 0.5 * (lo + hi)
        kim = theoretical_track_speeds(network, mid, mu, V_MEAN)
        rigid = theoretical_track_speeds(network, mid, mu, V_MEAN, row) if kind == "bend" else kim
        out.sections.append(SectionVerdict(idx, kind, measured, kim, rigid, section_mu(res, lo, hi)))
    return out


# ---------------------------------------------------------------------------------------------- report
def _git_revision() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=REPO, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _machine() -> str:
    return f"{os.cpu_count()} CPU cores ({platform.machine()}), Python {platform.python_version()}"


def _worst(result: MemberResult, kind: str) -> tuple[float, SectionVerdict] | None:
    """(band error %, section) of the member's worst track over its sections of `kind`; None without one."""
    errors = [(float(s.error_band[s.worst_track]), s) for s in result.sections if s.kind == kind]
    return max(errors, key=lambda e: abs(e[0]), default=None)


def _section_cell(sec: SectionVerdict, commanded: float) -> str:
    i = sec.worst_track
    text = f"{sec.index} {sec.kind}: {TRACKS[i]} {sec.error_band[i]:+.2f}"
    if sec.kind == "bend":
        text += f" (Kim {sec.error_kim[i]:+.2f}, rigid {sec.error_rigid[i]:+.2f}, mu {sec.mu_drift(commanded):+.1f})"
    return text if sec.passes(commanded) else f"**{text}**"


def render(results: Sequence[MemberResult], wall_s: float, command: str) -> str:
    by_case: dict[str, list[MemberResult]] = {}
    for r in results:
        by_case.setdefault(r.member.case, []).append(r)
    passed_cases = [c for c, rs in by_case.items() if all(r.passed for r in rs)]
    passed_members = sum(r.passed for r in results)
    worst = {kind: {id(r): w for r in results if (w := _worst(r, kind)) is not None} for kind in ("bend", "straight")}
    overall = {kind: max(((w, r) for r in results if (w := worst[kind].get(id(r))) is not None),
                         key=lambda x: abs(x[0][0]), default=None) for kind in ("bend", "straight")}
    lines = [
        "# Validation matrix",
        "",
        f"Generated by `{command}` - do not edit by hand; rerun it (`make validate`).",
        "",
        f"- git revision: `{_git_revision()}`",
        f"- date: {dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat()}",
        f"- machine: {_machine()}",
        f"- runs: {len(results)} ({len(by_case)} cases x {len(results) // max(len(by_case), 1)} members), "
        f"{wall_s / 60.0:.1f} min of wall time",
        "",
        "## What is judged",
        "",
        "Each run is the pure physics stepped like the nodes (`bench/paper_run.py`: the sim's world and the 3-OOD at",
        "the shipped 240 Hz physics and 30 Hz torque exchange, the command 120 rpm on the input shaft).",
        f"A case is a network and an orientation mu; its members are inserted {MEMBER_MU_STEP:g} deg and "
        f"{MEMBER_S_STEP * 1e3:g} mm apart.",
        "A member passes when it traverses the network without a traversal fault and, over each section's steady",
        "part (the whole body inside it), every track's mean speed is",
        f"- within {STRAIGHT_TOL:g} % of v = {V_MEAN * 1e3:.2f} mm/s in every straight;",
        f"- within {BEND_TOL:g} % of the band between Kim et al.'s law and the rigid-row law in every bend, both at "
        "the commanded mu and v (between the two laws is no error);",
        f"- and the orientation measured from the body pose, averaged over each bend, is within {MU_TOL_DEG:g} deg "
        "of the commanded one.",
        "",
        "A case passes when every member passes. Cells: the section's worst track, its error from the band in %",
        "(bends: also from Kim and from the rigid-row law, and the measured mu's drift in deg); a miss is in bold.",
        "Starts: the scenario runner's (120 rpm from t = 0), and by hand: the motor commanded 0 (the differential",
        f"holds the tracks) until {BY_HAND_DELAYS[0]:g}-{BY_HAND_DELAYS[1]:g} s of sim time, spread over the members, "
        "then 120 rpm; the robot sits on its springs meanwhile.",
        "",
        "## Summary",
        "",
        f"- **{len(passed_cases)} of {len(by_case)} cases pass** (every member); {passed_members} of "
        f"{len(results)} members pass.",
    ]
    if overall["bend"] is not None:
        (e, sec), r = overall["bend"]
        i = sec.worst_track
        lines.append(f"- worst bend: {r.member.case} member {r.member.index}, section {sec.index}, track "
                     f"{TRACKS[i]}: {e:+.2f} % from the band (Kim {sec.error_kim[i]:+.2f} %, rigid row "
                     f"{sec.error_rigid[i]:+.2f} %).")
    if overall["straight"] is not None:
        (e, sec), r = overall["straight"]
        lines.append(f"- worst straight: {r.member.case} member {r.member.index}, section {sec.index}, track "
                     f"{TRACKS[sec.worst_track]}: {e:+.2f} %.")
    faulted = [r for r in results if r.faults]
    lines.append(f"- traversal faults: {len(faulted)} members"
                 + ("." if not faulted else ": " + "; ".join(f"{r.member.case} member {r.member.index}: "
                                                             f"{', '.join(r.faults)}" for r in faulted[:10])))
    lines += ["", "## Cases", "", "| case | members passed | worst bend (band %) | worst straight (%) | max mu drift "
              "in a bend (deg) |", "| --- | --- | --- | --- | --- |"]
    for case, rs in by_case.items():
        bends = [worst["bend"][id(r)][0] for r in rs if id(r) in worst["bend"]]
        straights = [worst["straight"][id(r)][0] for r in rs if id(r) in worst["straight"]]
        drift = [abs(s.mu_drift(r.member.mu_deg)) for r in rs for s in r.sections if s.kind == "bend"]
        cells = [f"{max(bends, key=abs):+.2f}" if bends else "-",
                 f"{max(straights, key=abs):+.2f}" if straights else "-", f"{max(drift):.1f}" if drift else "-"]
        lines.append(f"| {case} | {sum(r.passed for r in rs)} / {len(rs)} | " + " | ".join(cells) + " |")
    lines += ["", "## Every member", "", "| case | member (d_mu deg, d_s mm; by hand: command at s) | result | "
              "sections: worst track |",
              "| --- | --- | --- | --- |"]
    for r in results:
        m = r.member
        verdict = "pass" if r.passed else ("FAULT: " + "; ".join(r.faults) if r.faults else "miss")
        cells = "; ".join(_section_cell(s, m.mu_deg) for s in r.sections)
        at = f"; {m.command_time:g}" if m.start == BY_HAND else ""
        lines.append(f"| {m.case} | {m.index} ({m.d_mu:+.2f}, {m.d_s * 1e3:+.2f}{at}) | {verdict} | {cells} |")
    return "\n".join(lines) + "\n"


def all_members(members: int, quick: bool, world: tuple[tuple[str, object], ...] = ()) -> list[Member]:
    cases = CASES if not quick else (("paper", (45.0,), BY_HAND), ("short_radius_elbow", (0.0,), RUNNER))
    return [m for network, mus, start in cases for mu in mus
            for m in members_of(network, mu, members, start, world)]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at a time (default: the cores)")
    ap.add_argument("--members", type=int, default=5, help="ensemble members per case (default 5)")
    ap.add_argument("--quick", action="store_true", help="two cases only (a check of the matrix itself)")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "validation.md")
    ap.add_argument("--wall-contact", choices=WALL_CONTACTS, default=WorldSettings.wall_contact,
                    help="what the rollers touch (default %(default)s; docs/model.md, 'The exact wall')")
    ap.add_argument("--friction-cone", action="store_true",
                    help="Bullet's implicit friction cone instead of the pyramid (docs/model.md, 'Friction pyramid')")
    ap.add_argument("--wall-facets", type=int, default=WorldSettings.wall_facets,
                    help="polygon sides of the wall mesh (default %(default)s; docs/model.md, 'The exact wall')")
    args = ap.parse_args(argv)
    from tqdm import tqdm

    chosen = (("wall_contact", args.wall_contact), ("friction_cone", args.friction_cone),
              ("wall_facets", args.wall_facets))
    world = tuple((k, v) for k, v in chosen if v != getattr(WorldSettings, k))
    todo = all_members(args.members, args.quick, world)
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(tqdm(pool.map(run_member, todo), total=len(todo), unit="run", desc="validation matrix",
                            disable=None))
    wall = time.monotonic() - t0
    command = " ".join(["python bench/validation_matrix.py", *(sys.argv[1:] if argv is None else argv)])
    text = render(results, wall, command)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    summary = text.split("## Summary", 1)[1].split("## Cases", 1)[0].strip()
    print(summary)
    print(f"written: {args.out} ({wall / 60.0:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
