"""Bad input never gives a traceback: the shipped YAML files, mutated by hypothesis, fed to each loader and through
the command-line entry points in-process (`scenario --check`, `analyze`), and broken bags fed to `analyze` and
`repair`. Every refusal is one `prog: error: file: key: reason` line with exit code 2."""

from __future__ import annotations

import contextlib
import copy
import io
import math
import re
import shutil
from pathlib import Path

import bagfactory as bf
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpc3_bringup import scenario as scenario_cli
from mpc3_common.cli import EXIT_OK, EXIT_USAGE
from mpc3_common.config import ConfigError, config_dir, load_network, load_robot, load_scenario
from mpc3_common.config.fit import check_robot_fits
from mpc3_common.geometry import PipeNetwork
from mpc3_monitor import analyze, repair
from mpc3_monitor.recorder import SIDECAR_NAME

CONFIG = config_dir()
SHIPPED = {
    "network": sorted((CONFIG / "networks").glob("*.yaml")),
    "robot": [CONFIG / "robot.yaml"],
    "scenario": sorted((CONFIG / "scenarios").glob("*.yaml")),
}
# 60 examples per test in `make test`; the "explore" profile of `make fuzz` draws its own, many more
FUZZ = settings(max_examples=max(60, settings.default.max_examples // 4), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
# one line per problem: the file, a key (dotted path, <file>, <yaml>, <root>), the reason
PROBLEM_LINE = re.compile(r"^(?P<file>[^:]+): (?P<key>[^:\s]+): (?P<reason>\S.*)$")
CLI_ERROR = re.compile(r"^(scenario|analyze|repair): error: \S.*$")

# Values a careless edit or a broken generator puts where a number, a string or a mapping belongs.
ODD_VALUES = st.sampled_from([
    None, True, 0, -1, -0.0, 1e-300, 1e308, -1e308, math.nan, math.inf, -math.inf, 10**30, "", "x", "1.0",
    [], {}, [1.0] * 500, {"a": 1}, 400, 0.1, -0.1, 360.0, 1000.0,
])


def _leaves(data, path=()):
    """Every key path of a parsed YAML document, inner nodes included."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _leaves(v, (*path, i))
    if path:
        yield path


def _mutate(data, path, value, delete: bool):
    parent = data
    for part in path[:-1]:
        parent = parent[part]
    if delete and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = copy.deepcopy(value)     # a fresh object: never a cycle through a shared one


@st.composite
def mutated_yaml(draw, kind: str) -> str:
    """A shipped file of `kind` with one to three of its keys deleted or set to an odd value, as YAML text."""
    source = draw(st.sampled_from(SHIPPED[kind]))
    data = yaml.safe_load(source.read_text())
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_leaves(data))
        if not paths:
            break
        _mutate(data, draw(st.sampled_from(paths)), draw(ODD_VALUES), draw(st.booleans()))
    return yaml.safe_dump(data)


RAW_BREAKAGES = ["empty", "not_utf8", "directory", "truncated", "tabs", "duplicate_key", "list"]


def _write_raw(path: Path, kind: str, breakage: str) -> None:
    text = SHIPPED[kind][0].read_text()
    if breakage == "directory":
        path.mkdir()
        return
    raw = {
        "empty": b"",
        "not_utf8": text.encode()[:40] + b"\xff\xfe\x80 bad bytes\n",
        "truncated": text.encode()[: len(text) // 3],
        "tabs": text.replace("  ", "\t").encode(),
        "duplicate_key": (text + f"\n{kind}: {{}}\n").encode(),        # the root key (network:, ...) twice
        "list": b"- 1\n- 2\n",
    }[breakage]
    path.write_bytes(raw)


PAPER = PipeNetwork.from_config(load_network(CONFIG / "networks" / "paper.yaml"))


def _load(kind: str, path: Path):
    """What a node or tool does with a file of `kind`: load it and build what it is used for."""
    if kind == "network":
        return PipeNetwork.from_config(load_network(path))
    if kind == "robot":
        robot = load_robot(path)
        check_robot_fits(robot, PAPER, "paper.yaml", str(path))
        return robot
    return load_scenario(path)


def _assert_problem_lines(exc: ConfigError, path: Path) -> None:
    lines = str(exc).splitlines()
    assert lines, "a ConfigError without a problem"
    for line in lines:
        m = PROBLEM_LINE.match(line)
        assert m, f"not a 'file: key: reason' line: {line!r}"
        assert m["file"] in (str(path), "paper.yaml")


@pytest.mark.parametrize("kind", sorted(SHIPPED))
@FUZZ
@given(data=st.data())
def test_a_mutated_file_loads_or_is_refused_with_file_key_reason(kind, data, tmp_path_factory):
    path = tmp_path_factory.mktemp(kind) / f"{kind}.yaml"
    path.write_text(data.draw(mutated_yaml(kind)))
    try:
        _load(kind, path)
    except ConfigError as exc:
        _assert_problem_lines(exc, path)


@pytest.mark.parametrize("kind", sorted(SHIPPED))
@pytest.mark.parametrize("breakage", RAW_BREAKAGES)
def test_a_broken_file_is_refused_with_file_key_reason(kind, breakage, tmp_path):
    path = tmp_path / f"{kind}.yaml"
    _write_raw(path, kind, breakage)
    with pytest.raises(ConfigError) as info:
        _load(kind, path)
    _assert_problem_lines(info.value, path)


def _run(main, argv: list[str]) -> tuple[int, str]:
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(argv)
    return code, err.getvalue()


def _assert_clean_refusal(code: int, err: str) -> None:
    assert "Traceback" not in err, err
    assert code in (EXIT_OK, EXIT_USAGE), f"exit code {code}:\n{err}"
    if code == EXIT_USAGE:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and CLI_ERROR.match(lines[0]), err


@FUZZ
@given(data=st.data(), broken=st.sampled_from(["scenario", "network", "robot"]))
def test_scenario_check_refuses_any_mutated_input_in_one_line(data, broken, tmp_path_factory):
    """`scenario FILE --check` with a mutated scenario, or a good scenario naming a mutated network or robot."""
    folder = tmp_path_factory.mktemp("scenario")
    scenario = yaml.safe_load((CONFIG / "scenarios" / "paper_mu0.yaml").read_text())
    if broken == "scenario":
        text = data.draw(mutated_yaml("scenario"))
    else:
        mutated = folder / f"{broken}.yaml"
        mutated.write_text(data.draw(mutated_yaml(broken)))
        scenario["scenario"][broken] = str(mutated)
        text = yaml.safe_dump(scenario)
    path = folder / "s.yaml"
    path.write_text(text)
    _assert_clean_refusal(*_run(scenario_cli.main, [str(path), "--check"]))


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory) -> Path:
    network_file = CONFIG / "networks" / "straight.yaml"
    network = PipeNetwork.from_config(load_network(network_file))
    run = bf.constant_speed_run(network, 0.0, 0.05, rate_hz=10.0)
    return bf.write_bag(tmp_path_factory.mktemp("bags") / "good", run, bf.run_custom_data(network_file, 0.0))


@FUZZ
@given(data=st.data(), option=st.sampled_from(["--network", "--robot"]))
def test_analyze_refuses_a_mutated_network_or_robot_in_one_line(data, option, good_bag, tmp_path_factory):
    folder = tmp_path_factory.mktemp("analyze")
    mutated = folder / "config.yaml"
    mutated.write_text(data.draw(mutated_yaml(option.removeprefix("--"))))
    _assert_clean_refusal(*_run(analyze.main, [str(good_bag), option, str(mutated), "--no-figures", "--quiet",
                                               "--out", str(folder / "out")]))


BAG_BREAKAGES = ["zero_length", "random_bytes", "truncated", "flipped_bytes", "metadata_lies", "metadata_garbage",
                 "metadata_missing", "storage_missing", "sidecar_garbage"]


def _break_bag(bag: Path, breakage: str, rnd) -> None:
    storage = next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))
    data = storage.read_bytes()
    if breakage == "zero_length":
        storage.write_bytes(b"")
    elif breakage == "random_bytes":
        storage.write_bytes(rnd.randbytes(rnd.choice([16, 4096, len(data)])))
    elif breakage == "truncated":
        storage.write_bytes(data[: rnd.randrange(1, len(data))])
    elif breakage == "flipped_bytes":
        b = bytearray(data)
        for _ in range(rnd.randint(1, 40)):
            b[rnd.randrange(len(b))] = rnd.randrange(256)
        storage.write_bytes(bytes(b))
    elif breakage == "metadata_lies":
        meta = bag / "metadata.yaml"
        meta.write_text(re.sub(r"message_count: (\d+)", lambda m: f"message_count: {int(m[1]) * 1000 + 7}",
                               meta.read_text()))
    elif breakage == "metadata_garbage":
        (bag / "metadata.yaml").write_bytes(rnd.randbytes(300))
    elif breakage == "metadata_missing":
        (bag / "metadata.yaml").unlink()
    elif breakage == "storage_missing":
        storage.unlink()
    elif breakage == "sidecar_garbage":
        (bag / "metadata.yaml").unlink()
        (bag / SIDECAR_NAME).write_bytes(rnd.randbytes(200))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize("breakage", BAG_BREAKAGES)
@pytest.mark.parametrize("seed", range(3))
def test_analyze_and_repair_refuse_a_broken_bag_in_one_line(storage, breakage, seed, tmp_path):
    import random

    network_file = CONFIG / "networks" / "straight.yaml"
    network = PipeNetwork.from_config(load_network(network_file))
    run = bf.constant_speed_run(network, 0.0, 0.05, rate_hz=5.0)
    bag = bf.write_bag(tmp_path / "bag", run, bf.run_custom_data(network_file, 0.0), storage=storage)
    _break_bag(bag, breakage, random.Random(f"{storage}-{breakage}-{seed}"))
    for main, argv in ((analyze.main, [str(bag), "--no-figures", "--quiet", "--out", str(tmp_path / "out")]),
                       (repair.main, [str(bag)]),
                       (analyze.main, [str(bag), "--no-figures", "--quiet", "--out", str(tmp_path / "out2")])):
        _assert_clean_refusal(*_run(main, argv))
    shutil.rmtree(bag, ignore_errors=True)


def test_a_scenario_naming_a_broken_network_is_refused_before_anything_starts(tmp_path):
    """A negative radius and a 400 deg bend: one line naming the file and the first key, exit code 2."""
    network = tmp_path / "broken.yaml"
    network.write_text(yaml.safe_dump({"network": {"name": "broken", "inner_radius": -0.1, "sections": [
        {"type": "straight", "length": 0.5}, {"type": "bend", "angle_deg": 400.0, "radius": 0.4}]}}))
    scenario = yaml.safe_load((CONFIG / "scenarios" / "paper_mu0.yaml").read_text())
    scenario["scenario"]["network"] = str(network)
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scenario))
    code, err = _run(scenario_cli.main, [str(path), "--runs-dir", str(tmp_path / "runs"), "--quiet"])
    assert code == EXIT_USAGE, err
    assert err.strip() == (f"scenario: error: {network}: network.inner_radius: Input should be greater than or equal"
                           f" to 0.01 (and 1 more problem)"), err
    assert not (tmp_path / "runs").exists()          # nothing was started, no bag folder made
