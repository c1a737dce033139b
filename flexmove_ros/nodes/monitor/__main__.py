"""``python -m flexmove_ros.nodes.monitor``: the node."""

from .node import main

if __name__ == "__main__":
    main()
