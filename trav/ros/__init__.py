"""trav on a live ROS 2 robot (docs/ros2.md): ``python -m trav.ros.node`` (the node) and
``python -m trav.ros.play`` (a recorded drive published on the node's topics).

A thin shell over :mod:`trav.deploy`: message conversion (:mod:`trav.ros.convert`), stamp
pairing and odometry interpolation (:mod:`trav.ros.pairing`, no rclpy), parameters
(:mod:`trav.ros.params`) and timing. Nothing outside this package imports rclpy; it comes
with ``pip install -e '.[ros]'`` (the ROS 2 Jazzy wheels) or a sourced ROS 2 install.
"""
