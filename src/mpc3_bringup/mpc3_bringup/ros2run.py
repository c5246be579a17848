"""Start an installed node the way `ros2 run PKG EXE --ros-args ...` does, without the `ros2` CLI.

`ros2 run` looks PKG up in AMENT_PREFIX_PATH and executes `<prefix>/lib/PKG/EXE` with the remaining arguments.
The scenario runner and the tests use this module so that they start exactly what a ROS 2 user would.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path


class ExecutableNotFoundError(FileNotFoundError):
    pass


def find_executable(package: str, executable: str, env: Mapping[str, str] | None = None) -> Path:
    """`<prefix>/lib/<package>/<executable>` for the first prefix of AMENT_PREFIX_PATH that has it."""
    env = os.environ if env is None else env
    prefixes = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes:
        candidate = Path(prefix) / "lib" / package / executable
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise ExecutableNotFoundError(
        f"no executable {executable!r} of package {package!r} in AMENT_PREFIX_PATH "
        f"({len(prefixes)} prefixes): build the workspace and source install/setup.bash"
    )


def workspace_env(install_dir: str | os.PathLike[str], base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment `source <install_dir>/setup.bash` gives, for the packages of one colcon install space."""
    env = dict(os.environ if base is None else base)
    install = Path(install_dir).resolve()
    packages = sorted(p for p in install.iterdir() if (p / "share" / p.name / "package.xml").is_file())
    site = [str(p / "lib" / "python3.11" / "site-packages") for p in packages]
    prefixes = [str(p) for p in packages]
    for var, new in (("AMENT_PREFIX_PATH", prefixes), ("PYTHONPATH", site)):
        old = [x for x in env.get(var, "").split(os.pathsep) if x and x not in new]
        env[var] = os.pathsep.join(new + old)
    return env


def ros2_run_command(
    package: str,
    executable: str,
    params_files: Sequence[str | os.PathLike[str]] = (),
    parameters: Mapping[str, object] | None = None,
    extra_args: Sequence[str] = (),
    env: Mapping[str, str] | None = None,
) -> list[str]:
    """argv of `ros2 run package executable [extra_args] --ros-args --params-file F ... -p k:=v ...`."""
    argv = [str(find_executable(package, executable, env)), *extra_args]
    ros_args: list[str] = []
    for f in params_files:
        ros_args += ["--params-file", str(f)]
    for key, value in (parameters or {}).items():
        ros_args += ["-p", f"{key}:={_param_text(value)}"]
    return argv + (["--ros-args", *ros_args] if ros_args else [])


def _param_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_param_text(v) for v in value) + "]"
    return str(value)


def start(argv: Sequence[str], env: Mapping[str, str], log_path: str | os.PathLike[str] | None = None,
          **kwargs) -> subprocess.Popen:
    """Start a node process in its own process group; stdout+stderr go to `log_path` (or a pipe)."""
    out = open(log_path, "wb") if log_path else subprocess.PIPE  # noqa: SIM115 - owned by the Popen
    return subprocess.Popen(list(argv), env=dict(env), stdout=out, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True, **kwargs)
