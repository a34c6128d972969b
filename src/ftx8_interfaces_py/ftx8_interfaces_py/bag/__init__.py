"""Bag I/O for ftx8: rosbag2-layout MCAP bags (what ``ros2 bag`` and Foxglove read) without rosbag2.

- :mod:`.msgdefs`: ``ros2msg`` schemas with nested definitions and type hashes from installed files.
- :mod:`.qos`: QoS profiles <-> the ``offered_qos_profiles`` YAML.
- :mod:`.writer`: :class:`BagWriter` (raw CDR in, zstd-chunked MCAP + ``metadata.yaml`` out).
- :mod:`.reader`: :func:`open_bag`, :func:`info_text`, :func:`recover` (damaged bag -> complete bag).
- :mod:`.chunks`: messages through the file's chunk and message indexes (what :class:`BagReader` reads).
- :mod:`.layout`: a topic's numeric fields as columns of its messages' bytes (``series.field_series``).
- :mod:`.salvage`: the record-by-record scan behind :func:`recover` (intact chunks kept, damage counted).
- :mod:`.fmt`: YAML echo formatting and field paths.

The package imports numpy, PyYAML and mcap; rclpy only inside functions that need it.
"""
from .fmt import FieldError, get_field, to_plain, to_yaml
from .msgdefs import MsgDefError, message_class, normalize_type, schema_text, type_hash
from .reader import BagError, BagReader, DecodeError, TopicInfo, info_text, open_bag, recover, recover_report
from .writer import BagWriteError, BagWriter, mcap_path_for

__all__ = ["FieldError", "get_field", "to_plain", "to_yaml", "MsgDefError", "message_class",
           "normalize_type", "schema_text", "type_hash", "BagError", "BagReader", "DecodeError",
           "TopicInfo", "info_text", "open_bag", "recover", "recover_report", "BagWriteError", "BagWriter", "mcap_path_for"]
