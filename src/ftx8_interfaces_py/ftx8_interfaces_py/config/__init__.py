"""Strict, typed configuration: parameter dataclasses loaded from ROS-2-layout YAML files
(``loader``), and copies of a config folder with keys overridden (``edit``, for sweeps and studies).
No rclpy. Errors name the file, key, value and bound (``ConfigError``).
"""
from .loader import (ConfigError, DuplicateKeyError, default_config_dir, describe, from_dict, load_section,
                     load_yaml, node_params, param, parse_yaml, to_dict, with_overrides)

__all__ = ["ConfigError", "param", "from_dict", "to_dict", "load_yaml", "node_params", "load_section", "describe",
           "with_overrides", "parse_yaml", "DuplicateKeyError", "default_config_dir"]
