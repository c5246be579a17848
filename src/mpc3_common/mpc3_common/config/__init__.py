"""The shared config loader: every YAML file under config/ is read and validated here."""

from .errors import ConfigError, ConfigProblem
from .loader import config_dir, load_model, read_yaml, resolve_config_path
from .network import NetworkConfig, load_network
from .robot import RobotConfig, load_robot
from .scenario import ScenarioConfig, load_scenario

__all__ = ["ConfigError", "ConfigProblem", "NetworkConfig", "RobotConfig", "ScenarioConfig", "config_dir", "load_model",
           "load_network", "load_robot", "load_scenario", "read_yaml", "resolve_config_path"]
