"""Pure-physics benchmark of the paper's run (no ROS): speed and track-speed accuracy of mpc3_sim.world.

The tracks are driven by the real 3-OOD (mpc3_differential's `ood3` drivetrain with the values of
config/params/differential.yaml, stepped as the node steps it: see bench/paper_run.py): equal output torques,
its motor servo holding the input at 120 rpm, i.e. the mean track speed at 12 rpm = 50.27 mm/s. Prints, per mu,
sim seconds, wall seconds and the real-time factor (target >= 8x), and per section the mean track speeds over
its steady part (robot fully inside) against Kim et al. with the targets: straights within 1 %, bends within
1.5 %: first with the commanded mu and v = 50.27 mm/s (the target), then sample by sample with the measured mu
(the robot may roll) and v = the mean track speed (the paper's own theory uses the measured v). For each bend
it also prints the body's heading off the centreline tangent (the lag behind the bend, docs/model.md) and
each front caster's mean yaw against the yaw that rolls its track along its path at the measured mu, and the
speeds compared with rigid rows of the model's rollers (kinematics.rigid_row_track_speeds: where a straight row
touches a bend's wall, the body centred and aligned), with how far those rows themselves are off Kim's law.

    python bench/bench_physics.py                      # mu = 0, 30, 60 deg, whole network, control 30 Hz
    python bench/bench_physics.py --control-rate 240   # torques exchanged every physics step
    python bench/bench_physics.py --quick              # mu = 0 only, stops after the elbow
    python bench/bench_physics.py --ensemble 5         # 5 runs per mu: bend errors as mean +- s.d.
    python bench/bench_physics.py --wall-contact exact # the rollers against the exact wall, not the mesh
    python bench/bench_physics.py --network elbow_horizontal --gravity 0   # another network, weightless

Per bend it also prints the roll over the steady part (the measured mu at its end minus at its start), each
module's spring compression and each track's normal force: the tug between the modules that rolls the robot in a
bend out of the vertical (docs/model.md, "Roll in a bend across gravity").
"""

from __future__ import annotations

import argparse

import numpy as np
from paper_run import (
    COL_S,
    WALL_CONTACTS,
    ConfigError,
    WorldSettings,
    body_heading_error,
    front_caster_needed,
    front_caster_yaws,
    kim_errors,
    largest_turn,
    module_loads,
    paper_network,
    paper_robot,
    paper_run,
    section_mu,
    section_roll,
    steady_section_speeds,
    traversal_faults,
)

TOLERANCE = {"straight": 1.0, "bend": 1.5}   # %, the targets
SPEED_TARGET = 8.0                            # x real time
TURN_SPAN = 0.05     # m of travel over which a bend's out-of-plane heading change is judged
TURN_FLAG = 0.02     # rad: a larger change within TURN_SPAN is a yaw transition, not heading noise (steady
                     # bends: 4-11 mrad in 50 mm)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--network", default="paper", metavar="NAME",
                    help="config/networks/NAME.yaml (default paper; the targets are judged in any network)")
    ap.add_argument("--quick", action="store_true", help="mu = 0 only, up to the end of the second section")
    ap.add_argument("--mu", type=float, nargs="*", help="orientations in deg (default 0 30 60)")
    ap.add_argument("--control-rate", type=float, default=30.0,
                    help="Hz of the torque exchange (default 30: 8 physics steps each, as config/params/sim.yaml)")
    ap.add_argument("--physics-rate", type=float, default=WorldSettings.physics_rate_hz)
    ap.add_argument("--iterations", type=int, default=WorldSettings.solver_iterations)
    ap.add_argument("--residual-threshold", type=float, default=WorldSettings.solver_residual_threshold,
                    help="the solver stops below this residual (default %(default)g; docs/model.md, "
                         "'What a converged solver does')")
    ap.add_argument("--contact-processing", type=float, default=WorldSettings.contact_processing_threshold,
                    help="m, contact points farther from the wall stay out of the solver (default %(default)g)")
    ap.add_argument("--ensemble", type=int, default=1, metavar="N",
                    help="N runs per mu, inserted at mu + k x --spread (k = 0..N-1): the bends' errors as mean, "
                         "s.d. and worst member (the run is chaotic: tiny changes move a bend's mean by tenths of "
                         "a percent)")
    ap.add_argument("--spread", type=float, default=1e-4, help="deg between the ensemble's insertion orientations")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="change config/robot.yaml for this run: a dotted key under robot and a YAML value, e.g. "
                         "module.track.cornering.max_ratio=0.45 or module.track.roller_yaw=null; repeatable")
    ap.add_argument("--gravity", type=float, default=WorldSettings.gravity, help="m/s^2 (0: the bends' geometry alone)")
    ap.add_argument("--wall-contact", choices=WALL_CONTACTS, default=WorldSettings.wall_contact,
                    help="what the rollers touch (default %(default)s; docs/model.md, 'The exact wall')")
    ap.add_argument("--wall-facets", type=int, default=WorldSettings.wall_facets,
                    help="polygon sides of the wall mesh (default %(default)s; docs/model.md, 'The exact wall')")
    ap.add_argument("--friction-cone", action="store_true",
                    help="Bullet's implicit friction cone instead of the pyramid (docs/model.md, 'Friction pyramid')")
    args = ap.parse_args(argv)
    try:
        network = paper_network(args.network)
    except (OSError, ConfigError) as exc:
        ap.error(str(exc))
    try:
        robot = paper_robot(args.overrides)
    except (ValueError, ConfigError) as exc:
        ap.error(str(exc))
    settings = WorldSettings(physics_rate_hz=args.physics_rate, solver_iterations=args.iterations,
                             solver_residual_threshold=args.residual_threshold,
                             contact_processing_threshold=args.contact_processing, gravity=args.gravity,
                             wall_contact=args.wall_contact, friction_cone=args.friction_cone,
                             wall_facets=args.wall_facets)
    mus = args.mu if args.mu else ([0.0] if args.quick else [0.0, 30.0, 60.0])
    stop = network.sections[1].s_end if args.quick else None
    control = args.control_rate or settings.physics_rate_hz
    all_ok = True
    ensembles: dict[float, list] = {}
    for mu in mus:
        # per control step: heading n, b (rad), front caster yaw and needed (rad), spring compression (m) and
        # normal force (N) of each module
        probes: list[np.ndarray] = []

        def probe(world, _torques, probes=probes) -> None:
            pr = world.progress()
            probes.append(np.concatenate((body_heading_error(world), front_caster_yaws(world),
                                          front_caster_needed(world, pr.mu, pr.s), *module_loads(world))))

        res = paper_run(mu, robot=robot, network=network, settings=settings, control_rate_hz=control, stop_s=stop,
                        each=probe)
        members = [res] + [paper_run(mu + k * args.spread, robot=robot, network=network, settings=settings,
                                     control_rate_hz=control, stop_s=stop) for k in range(1, args.ensemble)]
        ensembles[mu] = members
        diag = np.array(probes)
        rtf = res.real_time_factor
        faults = traversal_faults(res, network, robot.body.length / 2)
        passed = not faults
        print(f"mu = {mu:5.1f} deg: {'passed' if passed else 'DID NOT PASS: ' + '; '.join(faults)}; "
              f"sim {res.sim_time:.2f} s, "
              f"wall {res.wall_time:.2f} s, real-time factor {rtf:.1f}x (target {SPEED_TARGET:g}x: "
              f"{'ok' if rtf >= SPEED_TARGET else 'MISSED'}; physics {settings.physics_rate_hz:g} Hz, "
              f"{settings.solver_iterations} iterations to a residual of {settings.solver_residual_threshold:g}, "
              f"control {control:g} Hz)")
        all_ok &= passed and rtf >= SPEED_TARGET
        half = robot.body.length / 2
        windows = {idx: (lo, hi) for idx, _, _, lo, hi in steady_section_speeds(res, network, half)}
        fixed, measured = kim_errors(res, network, half), kim_errors(res, network, half, measured=True)
        row = robot.module.track.rigid_row()
        rows_fixed = kim_errors(res, network, half, rigid_row=row)
        rows_measured = kim_errors(res, network, half, measured=True, rigid_row=row)
        for (idx, kind, meas, theo, err), (_, _, _, _, err_m), (_, _, _, theo_r, _), (_, _, _, _, err_r) in zip(
                fixed, measured, rows_fixed, rows_measured, strict=True):
            ok = bool(abs(err).max() <= TOLERANCE[kind])
            all_ok &= ok
            lo, hi = windows[idx]
            steady = (res.rows[:, COL_S] >= lo) & (res.rows[:, COL_S] <= hi)
            sd = 100.0 * res.track_speeds[steady].std(axis=0) / res.track_speeds[steady].mean(axis=0)
            print(f"  section {idx} {kind:8s} measured A/B/C {meas[0] * 1e3:6.2f} {meas[1] * 1e3:6.2f} "
                  f"{meas[2] * 1e3:6.2f} mm/s  theory {theo[0] * 1e3:6.2f} {theo[1] * 1e3:6.2f} "
                  f"{theo[2] * 1e3:6.2f}  error % {err[0]:+5.2f} {err[1]:+5.2f} {err[2]:+5.2f}  "
                  f"(target {TOLERANCE[kind]:g} %: {'ok' if ok else 'MISSED'}); sd % of the mean "
                  f"{sd[0]:4.1f} {sd[1]:4.1f} {sd[2]:4.1f}")
            print(f"  {'':18s}vs Kim at the measured mu (mean {section_mu(res, *windows[idx]):5.1f} deg) and v"
                  f" (mean {meas.mean() * 1e3:5.2f} mm/s): error % {err_m[0]:+5.2f} {err_m[1]:+5.2f} "
                  f"{err_m[2]:+5.2f}  ({'ok' if abs(err_m).max() <= TOLERANCE[kind] else 'MISSED'})")
            if kind == "bend":
                floor = 100.0 * (theo_r - theo) / theo
                print(f"  {'':18s}vs rigid rows of rollers at the measured mu and v: error % {err_r[0]:+5.2f} "
                      f"{err_r[1]:+5.2f} {err_r[2]:+5.2f}; at the commanded mu the rows themselves are "
                      f"{floor[0]:+5.2f} {floor[1]:+5.2f} {floor[2]:+5.2f} % off Kim")
                lo, hi = windows[idx]
                sel = (res.rows[:, COL_S] > lo) & (res.rows[:, COL_S] < hi)
                d = diag[sel].mean(axis=0)
                yaw, need = np.degrees(d[2:5]), np.degrees(d[5:8])
                squeeze, load = d[8:11] * 1e3, d[11:14]
                print(f"  {'':18s}body heading off the tangent: n {d[0] * 1e3:+6.1f} b {d[1] * 1e3:+6.1f} mrad;"
                      f" front caster yaw A/B/C {yaw[0]:+5.1f} {yaw[1]:+5.1f} {yaw[2]:+5.1f} deg, rolling on the"
                      f" path needs {need[0]:+5.1f} {need[1]:+5.1f} {need[2]:+5.1f}")
                print(f"  {'':18s}roll over the steady part {section_roll(res, lo, hi):+5.2f} deg; spring "
                      f"compression A/B/C {squeeze[0]:4.1f} {squeeze[1]:4.1f} {squeeze[2]:4.1f} mm, normal force "
                      f"{load[0]:5.1f} {load[1]:5.1f} {load[2]:5.1f} N")
                turn = largest_turn(res.rows[:, COL_S], diag[:, 1], lo, hi, TURN_SPAN)
                if turn is not None:
                    change, at = turn
                    verdict = ("a yaw transition inside the steady part" if abs(change) > TURN_FLAG
                               else "steady")
                    print(f"  {'':18s}out-of-plane heading (b): largest change {change * 1e3:+6.1f} mrad in "
                          f"{TURN_SPAN * 1e3:.0f} mm, from s = {at:.3f} m ({verdict})")
    if args.ensemble > 1:
        all_ok &= print_ensembles(ensembles, network, robot.body.length / 2, args.spread)
    print("all targets met" if all_ok else "some targets MISSED")
    return 0


def print_ensembles(ensembles: dict[float, list], network, half: float, spread: float) -> bool:
    """Per mu and section: each track's error against Kim (commanded mu) over the ensemble's members, as mean,
    s.d. and worst member; ok when the mean is within the target. Also the mean error at the measured mu."""
    n = len(next(iter(ensembles.values())))
    print(f"ensemble: {n} runs per mu, inserted at mu + k x {spread:g} deg (k = 0..{n - 1}); error % against Kim "
          "at the commanded mu as mean +- s.d. (worst member), and the mean at the measured mu")
    ok_all = True
    for mu, members in ensembles.items():
        failed = {k: faults for k, r in enumerate(members) if (faults := traversal_faults(r, network, half))}
        for k, faults in failed.items():
            print(f"  mu = {mu:5.1f} deg, member {k}: DID NOT PASS: {'; '.join(faults)}")
        ok_all &= not failed
        fixed = [kim_errors(r, network, half) for r in members]
        measured = [kim_errors(r, network, half, measured=True) for r in members]
        for j, (idx, kind, *_rest) in enumerate(fixed[0]):
            if any(len(f) <= j or f[j][0] != idx for f in fixed):
                continue   # a member did not reach this section's steady part
            err = np.array([f[j][4] for f in fixed])             # (members, 3)
            err_m = np.array([m[j][4] for m in measured]).mean(axis=0)
            mean, sd = err.mean(axis=0), err.std(axis=0)
            worst = err[np.argmax(np.abs(err), axis=0), range(3)]
            ok = bool(np.abs(mean).max() <= TOLERANCE[kind])
            ok_all &= ok
            cells = "  ".join(f"{'ABC'[i]} {mean[i]:+5.2f} +- {sd[i]:4.2f} ({worst[i]:+5.2f})" for i in range(3))
            print(f"  mu = {mu:5.1f} section {idx} {kind:8s} {cells}  measured mu: {err_m[0]:+5.2f} "
                  f"{err_m[1]:+5.2f} {err_m[2]:+5.2f}  (target {TOLERANCE[kind]:g} % on the mean: "
                  f"{'ok' if ok else 'MISSED'})")
    return ok_all


if __name__ == "__main__":
    raise SystemExit(main())
