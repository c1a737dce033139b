"""``python -m flexmove_ros.tools.bench ROLE ...``: a helper role of a benchmark."""

from .roles import main

main()
