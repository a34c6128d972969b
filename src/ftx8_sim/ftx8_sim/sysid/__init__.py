"""System identification from a flight log (docs/sysid.md): bag -> arrays (:mod:`.data`), the plant's
equations (1)-(4) as least-squares problems and their fit (:mod:`.estimate`), the controllers'
``vehicle.yaml`` and the JSON record (:mod:`.report`), and the identification flight on a plant of
its own (:mod:`.flight`). Numpy, scipy, mcap; no rclpy."""
