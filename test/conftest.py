import pytest

from flexmove_ros.io.config import default_params, limits_from_params, robot_from_params


@pytest.fixture(scope="session")
def robot():
    return robot_from_params(default_params("planner"))


@pytest.fixture(scope="session")
def limits():
    return limits_from_params(default_params("planner"))
