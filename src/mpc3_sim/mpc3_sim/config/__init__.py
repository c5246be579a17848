"""The shared config loader: every YAML file under config/ is read and validated here."""

from .errors import ConfigError, ConfigProblem
from .loader import config_dir, load_model, read_yaml, resolve_config_path

__all__ = ["ConfigError", "ConfigProblem", "config_dir", "load_model", "read_yaml", "resolve_config_path"]
