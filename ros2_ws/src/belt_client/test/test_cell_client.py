"""A CellClient's own refusals, in process (no graph to drive): bad arguments are refused
before anything is asked of the cell, a wait runs out naming what and where to look, and a
node of its graph that dies ends a wait with its name."""

import math
import os

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMessage

from belt_client.cell_client import CellClient
from belt_client.errors import CellError, CellTimeout, NodeDied
from belt_client.timing import EpisodeTiming
from belt_common.process_graph import Graph, NodeSpec

# Away from every other test's domain: nothing answers here.
os.environ.setdefault('ROS_DOMAIN_ID', str(200 + os.getpid() % 30))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


@pytest.fixture
def client():
    with CellClient(timing=EpisodeTiming(service_timeout=0.2, wall_timeout=0.2)) as client:
        yield client


@pytest.mark.parametrize('seed', [math.nan, -2, 2 ** 31, 1.5])
def test_a_bad_seed_is_refused_before_the_sim_is_asked(client, seed):
    with pytest.raises(ValueError, match='seed must be'):
        client.reset(seed)
    assert client.last_reset is None


def test_a_bad_goal_is_refused_before_the_planner_is_asked(client):
    goal = np.eye(4)
    goal[0, 3] = math.nan
    with pytest.raises(ValueError, match='/planner/plan: goal has non-finite entries'):
        client.plan(goal)
    with pytest.raises(ValueError, match='start: bottom row must be 0 0 0 1'):
        client.policy_path(np.eye(4), start=np.ones((4, 4)))


def test_a_pulley_is_measured_after_a_reset_only(client):
    with pytest.raises(CellError, match='measure_pulley: no reset yet'):
        client.measure_pulley()


def test_an_empty_path_or_a_bad_start_is_not_followed(client):
    with pytest.raises(ValueError, match='the path has no poses'):
        client.follow(PathMessage())
    path = PathMessage(poses=[PoseStamped()])
    with pytest.raises(ValueError, match='start_s must be a finite sim time'):
        client.follow(path, start_s=math.nan)


def test_a_wait_that_runs_out_names_what_and_the_nodes_log(client):
    with pytest.raises(CellTimeout) as error:
        client.wait_until_ready()
    assert str(error.value) == ('the sim and the controller in lockstep (the sim holding '
                                'until the first reset): nothing after 0 s (see the log of '
                                'node sim)')
    with pytest.raises(CellTimeout, match=r'service /sim/set_parameters is not available: '
                       r'nothing after 0 s \(see the log of node sim\)'):
        client.reset(3)


@pytest.mark.timeout(60)
def test_a_node_that_dies_ends_the_wait_with_its_name(tmp_path):
    # A real sim, refused at its start (a parameter it does not declare): exit code 2.
    graph = Graph([NodeSpec('sim_bridge', 'sim', (), {'no_such_parameter': 1})],
                  tmp_path / 'logs')
    graph.start('sim')
    try:
        with CellClient(graph, EpisodeTiming(service_timeout=50.0)) as client:
            with pytest.raises(NodeDied) as error:
                client.wait_until_ready()
        assert str(error.value) == (f'node sim exited with code 2 (log: '
                                    f'{tmp_path / "logs" / "sim.log"})')
    finally:
        graph.stop_all()
