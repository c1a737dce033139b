"""``python -m flexmove_ros.nodes.accelerometer``: the node."""

from .node import main

if __name__ == "__main__":
    main()
