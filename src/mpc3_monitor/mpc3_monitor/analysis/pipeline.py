"""Analyse one bag: run parameters, metric time series, section statistics, traversal time (no rclpy, no I/O
beyond reading the bag and the config files)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mpc3_common import interfaces as api

from .. import metrics as mt
from .. import sections as sx
from .bag_reader import AnalysisError, BagData, read_bag, truncated

PAPER_ROBOT_LENGTH = 0.200  # m, L_R, used only when no robot config can be read
PAPER_ROW = ([-0.08, 0.0, 0.08], 0.02)  # m, the paper's roller offsets and radius, likewise
RIGID_THEORY = "rigid_theory"  # the extra series of the rigid-row law's track speeds (m/s)
SMOOTHED = "smoothed"  # the spread of the track speeds after the centred moving average of AnalysisOptions.smoothing


@dataclass(frozen=True)
class AnalysisOptions:
    """What the CLI can override; None means: take it from the bag's custom data (then the fallbacks)."""

    network: str | None = None  # network config file
    orientation_deg: float | None = None  # mu of the theory; None: bag's mpc3.orientation_deg, else measured
    measured_mu: bool = False  # theory at the mu the sim measured at each sample
    robot: str | None = None  # robot config file (L_R and D_s)
    speed: float | None = None  # m/s, v of the theory; None: the (smoothed) mean of the three track speeds
    # m trimmed from both ends of every steady window: 20 mm (0.4 s at 50 mm/s) keeps the start-up acceleration and
    # the entry/exit transients out of the steady means (without it the straights' APE read 0.5 % instead of 0.05 %)
    settle_margin: float = 0.02
    slip_threshold: float = 0.05  # |slip ratio| above it is slip / drag
    min_normal_force: float = 1.0  # N, below it a track has no contact
    running_fraction: float = 0.5  # samples with v below this fraction of the nominal speed are not analysed
    smoothing: float = 0.5  # s, centred moving average of the track-mean speed used as v (and of the spread's)
    figures: bool = True
    progress: bool = False
    # end the analysis where the scenario runner stops a run: at the first sample out of the pipe, or at its stall
    # verdict (the bag's scenario, StallWatch). The nodes run on until they are stopped, for as long as the wall
    # clock takes, so that tail would not repeat.
    end_at_stop: bool = True
    run: int | None = None  # which run of a bag holding several (1-based; the sim's clock went back), None: the last


@dataclass(frozen=True)
class RunParameters:
    network_path: Path
    network: Any  # mpc3_common.geometry.PipeNetwork
    orientation: float | None  # rad; None: the measured mu series
    robot_length: float  # m
    sprocket_diameter: float  # m
    drivetrain: str
    scenario: str
    speed: float | None  # m/s, None: from the track speeds
    sources: dict[str, str] = field(default_factory=dict)  # where each value came from
    scenario_config: Any | None = None  # mpc3_common.config.scenario.ScenarioConfig the bag names, if found
    # (roller offsets m, roller radius m) of the robot's tracks for the rigid-row law; None: the band is Kim's alone
    rigid_row: tuple[list[float], float] | None = None


@dataclass(frozen=True)
class Traversal:
    path_length: float  # m, D_R = D_pipe - L_R
    s_begin: float  # m, where the body centre started the analysed path
    s_end: float  # m, D_pipe - L_R/2
    nominal_speed: float  # m/s, v
    expected_time: float  # s, D_R / v
    expected_time_from_start: float  # s, (s_end - s_begin) / v
    measured_time: float | None  # s, from the first movement to s_end; None: never reached
    final_s: float  # m
    mean_speed: float  # m/s, ds/dt over the measured traversal (or what was covered)
    mean_odom_speed: float  # m/s, |v| of /odom over the running samples

    @property
    def completed(self) -> bool:
        return self.measured_time is not None


@dataclass
class BagResult:
    path: Path
    params: RunParameters
    data: BagData
    t: np.ndarray  # s, from the first sample
    section: np.ndarray  # (N,) section index from s
    mu_theory: np.ndarray  # (N,) rad
    speed_ref: np.ndarray  # (N,) m/s, v used for the theory
    theory: np.ndarray  # (N, 3) m/s
    tracks: mt.TrackMetrics
    running: np.ndarray  # (N,) bool
    stats: list[sx.SectionStats]
    work: mt.SectionAccumulator
    traversal: Traversal
    options: AnalysisOptions = AnalysisOptions()
    crossings: list[Any] = field(default_factory=list)  # obstacles.FeatureCrossing, one per wall feature
    warnings: list[str] = field(default_factory=list)
    out_dir: Path | None = None
    files: list[Path] = field(default_factory=list)

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def spans(self) -> list[sx.SectionSpan]:
        return sx.section_spans(self.params.network)


def _float(text: str | None, what: str, bag: Path) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise AnalysisError(f"{bag}: custom data {what}: not a number: {text!r}") from None
    if not math.isfinite(value):
        raise AnalysisError(f"{bag}: custom data {what}: not finite: {text!r}")
    return value


def _load_network(path_text: str, source: str) -> tuple[Path, Any]:
    from mpc3_common.config import ConfigError, load_network, resolve_config_path
    from mpc3_common.geometry import PipeNetwork

    try:
        path = resolve_config_path(path_text)
        return path, PipeNetwork.from_config(load_network(path))
    except ConfigError as exc:
        raise AnalysisError(f"network config ({source}): {str(exc).splitlines()[0]}") from None
    except (ValueError, FileNotFoundError) as exc:
        raise AnalysisError(f"network config ({source}) {path_text}: {exc}") from None


def _scenario_file(name: str) -> Any | None:
    from mpc3_common.config import ConfigError, resolve_config_path
    from mpc3_common.config.scenario import load_scenario

    for candidate in (name, f"scenarios/{name}.yaml"):
        try:
            path = resolve_config_path(candidate)
            if path.is_file():
                return load_scenario(path)
        except (ConfigError, FileNotFoundError):
            continue
    return None


def run_parameters(data: BagData, options: AnalysisOptions) -> tuple[RunParameters, list[str]]:
    """The run's parameters: CLI options first, then the bag's custom data, then the fallbacks (with warnings)."""
    from mpc3_common.config import ConfigError, load_robot, resolve_config_path

    custom, bag, warnings, sources = data.custom, data.path, [], {}
    scenario_name = custom.get("mpc3.scenario", "")
    scenario = _scenario_file(scenario_name) if scenario_name else None

    sim_info = data.sim_run_info
    network_path = network = None
    if options.network is not None:
        network_text, sources["network"] = options.network, "--network"
    elif sim_info is not None:
        network_text, sources["network"] = sim_info.network_config, "the sim's /mpc3/sim/run_info in the bag"
        try:
            network_path, network = Path(sim_info.network_config), sim_info.pipe_network()
        except ValueError as exc:
            raise AnalysisError(f"{bag}: {exc}") from None
    elif "mpc3.network_config" in custom:
        network_text, sources["network"] = custom["mpc3.network_config"], "bag custom data mpc3.network_config"
    elif scenario is not None:
        network_text, sources["network"] = scenario.network, f"scenario {scenario_name}"
    else:
        raise AnalysisError(f"{bag}: the bag does not name its network (custom data mpc3.network_config); "
                            "give --network FILE")
    if network is None:
        network_path, network = _load_network(network_text, sources["network"])

    orientation: float | None
    if options.measured_mu:
        orientation, sources["orientation"] = None, "--measured-mu"
    elif options.orientation_deg is not None:
        orientation, sources["orientation"] = math.radians(options.orientation_deg), "--orientation-deg"
    elif sim_info is not None:
        orientation, sources["orientation"] = (math.radians(sim_info.orientation_deg),
                                               "the sim's /mpc3/sim/run_info in the bag")
    elif (deg := _float(custom.get("mpc3.orientation_deg"), "mpc3.orientation_deg", bag)) is not None:
        orientation, sources["orientation"] = math.radians(deg), "bag custom data mpc3.orientation_deg"
    elif scenario is not None:
        orientation, sources["orientation"] = math.radians(scenario.orientation_deg), f"scenario {scenario_name}"
    else:
        orientation, sources["orientation"] = None, "measured (/mpc3/progress)"
        warnings.append("no orientation in the bag's custom data: theory at the mu measured in /mpc3/progress")

    robot_text = (options.robot or (sim_info.robot_config if sim_info else None) or custom.get("mpc3.robot_config")
                  or (scenario.robot if scenario else "robot.yaml"))
    try:
        robot = load_robot(resolve_config_path(robot_text))
        robot_length, sprocket = robot.body.length, 2.0 * robot.module.track.sprocket_radius
        rigid_row: tuple[list[float], float] | None = robot.module.track.rigid_row()
        sources["robot"] = str(robot_text)
    except (ConfigError, FileNotFoundError) as exc:
        robot_length, sprocket, rigid_row = PAPER_ROBOT_LENGTH, mt.SPROCKET_DIAMETER, None
        sources["robot"] = "paper values"
        warnings.append(f"robot config unreadable ({str(exc).splitlines()[0]}): L_R = 0.200 m, D_s = 0.080 m, "
                        "no rigid-row law (the band is Kim's law alone)")

    speed = options.speed
    if speed is not None:
        sources["speed"] = "--speed"
    elif (speed := _float(custom.get("mpc3.nominal_speed"), "mpc3.nominal_speed", bag)) is not None:
        sources["speed"] = "bag custom data mpc3.nominal_speed"
    else:
        sources["speed"] = "mean of the three track speeds"

    params = RunParameters(
        network_path=network_path, network=network, orientation=orientation, robot_length=robot_length,
        sprocket_diameter=sprocket, drivetrain=options_or(data.drivetrain or custom.get(api.BAG_DRIVETRAIN),
                                                          scenario.drivetrain if scenario else "unknown"),
        scenario=scenario_name or bag.name, speed=speed, sources=sources, scenario_config=scenario,
        rigid_row=rigid_row)
    return params, warnings


def _until_stop(data: BagData, network: Any, scenario: Any | None, warnings: list[str]) -> BagData:
    """The samples up to where the scenario runner stops the run: the first one out of the pipe (s > length, or
    s < 0 backing out: the sim's /mpc3/finished), or its stall verdict (stall_verdict), whichever comes first."""
    past = np.nonzero((data.s > network.length) | (data.s < 0.0))[0]
    end = float(data.t[past[0]]) if past.size else math.inf
    verdict = stall_verdict(data.t, data.s, scenario) if scenario is not None else None
    if verdict is not None and verdict[0] < end:
        end = verdict[0]
        stop = scenario.stop
        warnings.append(f"the robot stalled: s = {verdict[1]:.3f} m did not advance {stop.stall_distance:g} m in "
                        f"{stop.stall_time:g} s of sim time; the analysis ends at t = {verdict[0]:.2f} s, where the "
                        f"scenario runner stopped the run ({int(np.count_nonzero(data.t > end))} later samples "
                        "left out)")
    return truncated(data, data.t <= end) if np.any(data.t > end) else data


def stall_verdict(t: np.ndarray, s: np.ndarray, scenario: Any) -> tuple[float, float] | None:
    """(t, s) of the first sample at which the scenario runner's stall check (health.StallWatch with the scenario's
    stop.stall_distance and stop.stall_time, the motor commanded by its profile) calls the robot stalled; None if
    it never does. t is sim time (s), as in /mpc3/progress."""
    from mpc3_common.config.scenario import profile_speed

    from ..health import StallWatch

    watch = StallWatch(scenario.stop.stall_distance, scenario.stop.stall_time)
    for ti, si in zip(t.tolist(), s.tolist(), strict=True):
        watch.update(ti, si, profile_speed(scenario.motor, ti) != 0.0)
        if watch.stalled:
            return ti, si
    return None


def options_or(value: str | None, fallback: str) -> str:
    return value if value else fallback


def moving_average(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """Centred moving average of x over `window` seconds of t (sample-count window from the median step)."""
    if x.size < 3 or window <= 0.0:
        return x.copy()
    step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    k = round(window / step) if step > 0.0 else 1
    if k <= 1:
        return x.copy()
    k = min(k, x.size)
    kernel = np.ones(k) / k
    padded = np.concatenate([np.full(k // 2, x[0]), x, np.full(k - 1 - k // 2, x[-1])])
    return np.convolve(padded, kernel, mode="valid")


def section_indices(network: Any, s: np.ndarray) -> np.ndarray:
    """network.section_index of every sample (vectorised, same boundary rule: a boundary starts a section)."""
    i = np.searchsorted(np.asarray(network.section_starts), s, side="right") - 1
    return np.clip(i, 0, len(network.sections) - 1)


def _traversal(t: np.ndarray, s: np.ndarray, running: np.ndarray, velocity: np.ndarray, network: Any,
               robot_length: float, nominal: float) -> Traversal:
    from mpc3_common.kinematics import robot_path_length

    path_length = robot_path_length(network, robot_length)
    s_start, s_end = robot_length / 2.0, network.length - robot_length / 2.0
    s_begin = max(s_start, float(s[0]))
    moved = mt.crossing_time(t, s, float(s[0]) + 1e-3)  # first movement (1 mm), so a standing start is left out
    reached = mt.crossing_time(t, s, s_end)
    measured = None if moved is None or reached is None else reached - moved
    if measured is not None and measured > 0.0:
        mean_speed = (s_end - float(s[0])) / measured
    else:
        k = np.flatnonzero(running)
        span = float(t[k[-1]] - t[k[0]]) if k.size > 1 else 0.0
        mean_speed = float(s[k[-1]] - s[k[0]]) / span if span > 0.0 else float("nan")
    odom = np.linalg.norm(velocity, axis=1)
    mean_odom = float(np.mean(odom[running])) if np.any(running) else float("nan")
    return Traversal(
        path_length=path_length, s_begin=s_begin, s_end=s_end, nominal_speed=nominal,
        expected_time=mt.expected_traversal_time(path_length, nominal),
        expected_time_from_start=mt.expected_traversal_time(s_end - s_begin, nominal),
        measured_time=measured, final_s=float(s[-1]), mean_speed=mean_speed, mean_odom_speed=mean_odom)


def row_half_span(params: RunParameters) -> tuple[float, float]:
    """(m) the roller row's half span (its end rollers from the tilt pivot) and its roller radius."""
    offsets, roller_radius = params.rigid_row if params.rigid_row is not None else PAPER_ROW
    return max(abs(x) for x in offsets), roller_radius


def module_ends(data: BagData, params: RunParameters) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) front and (N, 3) rear compression (m) of the modules (module_travel.end_compressions)."""
    from mpc3_common.module_travel import end_compressions

    return end_compressions(data.compression, data.tilt, row_half_span(params)[0])


def _crossings(network: Any, params: RunParameters, t: np.ndarray, s: np.ndarray, data: BagData,
               tracks: mt.TrackMetrics, smoothed: np.ndarray, rates: dict[str, np.ndarray]) -> list[Any]:
    """obstacles.feature_crossings of the network's wall features (none: [])."""
    if not network.features:
        return []
    from .obstacles import feature_crossings

    half_span, roller_radius = row_half_span(params)
    front, rear = module_ends(data, params)
    return feature_crossings(network.features, t, s, front, rear, data.tilt, tracks.normal_force, smoothed, rates,
                             data.motor_torque, half_span + roller_radius)


def analyze_data(data: BagData, options: AnalysisOptions = AnalysisOptions()) -> BagResult:
    """Every metric and statistic of one read bag."""
    params, warnings = run_parameters(data, options)
    if data.run_count > 1:
        warnings.insert(0, f"the bag holds {data.run_count} runs (the sim's clock went back: a reset, or a sim started "
                           f"again while the monitor recorded): this is run {data.run_number}; --run N picks another")
    network = params.network
    if options.end_at_stop and len(data) and np.all(np.isfinite(data.s)):
        data = _until_stop(data, network, params.scenario_config, warnings)
    thresholds = mt.SlipThresholds(slip_ratio=options.slip_threshold, min_normal_force=options.min_normal_force)
    tracks = mt.evaluate_tracks(
        data.omega, data.ground_speed, data.sliding[..., 0], data.sliding[..., 1], data.force[..., 0],
        data.force[..., 1], data.force[..., 2], thresholds, params.sprocket_diameter)
    t = data.t - data.t[0]
    s = data.s
    if not np.all(np.isfinite(s)):
        raise AnalysisError(f"{data.path}: /mpc3/progress holds non-finite arc lengths")
    section = section_indices(network, s)

    mean_speed = moving_average(t, np.nan_to_num(mt.reference_speed(tracks.track_speed)), options.smoothing)
    if params.speed is not None:
        speed_ref = np.full(t.shape, params.speed)
        nominal = params.speed
    else:
        speed_ref = mean_speed
        # while the body centre is in the pipe: the steps recorded after the run's end (the sim runs on until it
        # is stopped) would otherwise move the median with where the recording stopped
        positive = mean_speed[(mean_speed > 1e-4) & (s <= network.length)]
        nominal = float(np.median(positive)) if positive.size else 0.0
    running = mean_speed >= options.running_fraction * nominal if nominal > 0.0 else np.zeros(t.shape, bool)
    if not np.any(running):
        warnings.append("the tracks never reached speed: no sample is analysed")
    mu_theory = data.mu if params.orientation is None else np.full(t.shape, params.orientation)
    theory = mt.theoretical_speeds(network, s, mu_theory, speed_ref)
    rigid_theory = (mt.theoretical_speeds(network, s, mu_theory, speed_ref, params.rigid_row)
                    if params.rigid_row is not None else theory)

    rates = mt.contact_rates(data.sliding[..., 0], data.sliding[..., 1], data.force[..., 0], data.force[..., 1])
    # Once the body centre has left the pipe the tracks spin in the open air: not slip in the pipe.
    in_pipe = ((s >= 0.0) & (s <= network.length))[:, None]
    rates = {name: np.where(in_pipe, rate, 0.0) for name, rate in rates.items()}
    work = mt.integrate_by_section(t, section, rates)
    state = tracks.state
    extras = {
        "ground_speed": tracks.ground_speed, "slip": tracks.slip, "skid_speed": tracks.skid_speed,
        "slip_fraction": (state == mt.ContactState.SLIP).astype(float),
        "drag_fraction": (state == mt.ContactState.DRAG).astype(float),
        "no_contact_fraction": (state == mt.ContactState.NO_CONTACT).astype(float),
        "compression": data.compression, "normal_force": tracks.normal_force,
        "friction_power": tracks.friction_power, RIGID_THEORY: rigid_theory,
    }
    smoothed = np.column_stack([moving_average(t, tracks.track_speed[:, i], options.smoothing) for i in range(3)])
    stats = sx.section_statistics(t, s, tracks.track_speed, theory, sx.section_spans(network),
                                  params.robot_length, options.settle_margin, extras, include=running,
                                  spread_of={SMOOTHED: smoothed}, angle=data.mu)
    crossings = _crossings(network, params, t, s, data, tracks, smoothed, rates)
    traversal = _traversal(t, s, running, data.velocity, network, params.robot_length, nominal)
    if not traversal.completed:
        warnings.append(f"the robot did not reach the end of its path (s = {traversal.final_s:.3f} of "
                        f"{traversal.s_end:.3f} m)")
    return BagResult(path=data.path, params=params, data=data, t=t, section=section, mu_theory=mu_theory,
                     speed_ref=speed_ref, theory=theory, tracks=tracks, running=running, stats=stats, work=work,
                     traversal=traversal, options=options, crossings=crossings, warnings=warnings)


def analyze_bag(path: str | Path, options: AnalysisOptions = AnalysisOptions()) -> BagResult:
    """Read and analyse one bag (no files written)."""
    return analyze_data(read_bag(path, progress=options.progress, run=options.run), options)
