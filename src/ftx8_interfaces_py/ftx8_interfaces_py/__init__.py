"""Topic names, QoS profiles, frame ids and message <-> dataclass conversions of the ftx8 graph."""
