"""Episodes on parallel cells: the same episodes on one cell, on two local cells and on two
Ray actors of a local Ray cluster give the same outcomes and tensions, and their bags and
records end up in the run's directory."""

import ast
import json
import os
import re
from dataclasses import replace
from pathlib import Path

import pytest
from mcap.reader import make_reader

from belt_client.errors import CellTimeout
from belt_experiment.cell import EpisodeSpec
from belt_experiment.cell_pool import LocalCells, RayCells
from belt_experiment.config import load_experiment_config
from belt_experiment.experiment import Cells, Experiment
from belt_experiment.run import HeldOut, Run

# Truth seeds below 1000 (the held-out ranges are the results table's alone); the offline
# paths of the batch, one with the simulated person correcting.
SPECS = [EpisodeSpec('uncorrected_21', 'offline', 21, 0, operator=False),
         EpisodeSpec('corrected_22', 'human', 22, 1, operator=True)]


@pytest.fixture(scope='module')
def planned(tmp_path_factory):
    """A quick-mode run through its offline paths: what the episodes need."""
    run_dir = tmp_path_factory.mktemp('cells') / 'run'
    config = load_experiment_config()
    run = Run(run_dir, 'quick', False, HeldOut(21, 1))
    experiment = Experiment(config, 'quick', run, HeldOut(21, 1), Cells(1))
    for stage in ('identify', 'offline_paths'):
        run.mark(stage, 'done', 0.0, artefacts=getattr(experiment, stage)())
    return experiment


def run_on(pool_type, experiment, run_dir: Path, **options) -> dict[str, dict]:
    settings = replace(experiment.cell_settings(), run_dir=run_dir)
    records, failures, policies = {}, [], {}

    def on_message(message):
        if message[0] == 'episode':
            records[message[2]['id']] = {**message[2], 'cell': message[1]}
        elif message[0] == 'failed':
            failures.append(message)
        elif message[0] == 'up':  # the cell's nodes run now, until its episodes are done
            pids = ast.literal_eval(re.search(r'\(pids (\{.*?\})\)', message[2]).group(1))
            policies.update({(message[1], name): os.sched_getscheduler(pid)
                             for name, pid in pids.items()})
    pool_type(settings, **options).run(list(SPECS), on_message)
    assert not failures, failures
    # Cells sharing the cores: every node of each under SCHED_BATCH (woken, it does not
    # preempt another cell's); a cell alone: normal scheduling.
    cells = {record['cell'] for record in records.values()}
    assert {cell for cell, _ in policies} == cells and len(policies) >= 4 * len(cells)
    expected = os.SCHED_BATCH if len(cells) > 1 else os.SCHED_OTHER
    assert set(policies.values()) == {expected}, policies
    return records


def outcome(record: dict) -> tuple:
    metrics = record['metrics']
    return (record['success'], record['failure_reason'], record['peak_tension_n'],
            metrics['tension_n'], metrics['elongation_m'], record['correction_rms_mm'])


def same(a: tuple, b: tuple) -> bool:
    """The same outcome: the verdicts equal, the figures to 1e-9 relative. (Not to the last
    bit: an episode that starts at another sim time computes its times from other numbers,
    which differ in their last bits; anything the belt grew from a real difference would be
    far larger.)"""
    return a[:2] == b[:2] and a[2:] == pytest.approx(b[2:], rel=1e-9, abs=1e-12)


@pytest.mark.timeout(900)
def test_one_cell_two_cells_and_ray_give_the_same_episodes(planned, tmp_path):
    one = run_on(LocalCells, planned, tmp_path / 'one', count=1)
    two = run_on(LocalCells, planned, tmp_path / 'two', count=2)
    on_ray = run_on(RayCells, planned, tmp_path / 'ray', count=2, address='local')
    assert set(one) == set(two) == set(on_ray) == {spec.id for spec in SPECS}
    # One cell took them in cells.dispatch_order: the corrected episode first.
    assert list(one) == ['corrected_22', 'uncorrected_21']
    for spec in SPECS:
        outcomes = [outcome(records[spec.id]) for records in (one, two, on_ray)]
        assert same(outcomes[0], outcomes[1]) and same(outcomes[0], outcomes[2]), \
            (spec.id, outcomes)
        # Every step waited for its command and its push: none was taken without.
        for run, records in (('one', one), ('two', two), ('ray', on_ray)):
            metrics = records[spec.id]['metrics']
            assert metrics['lockstep_misses'] == 0 and metrics['human_lockstep_misses'] == 0, \
                (run, spec.id, records[spec.id]['cell'], metrics)
    # Two cells ran the two episodes, one each (each started its own graph on its domain).
    assert {record['cell'] for record in two.values()} == {0, 1}
    assert {record['cell'] for record in on_ray.values()} == {0, 1}
    for directory, records in (('two', two), ('ray', on_ray)):
        for spec in SPECS:
            bag = Path(records[spec.id]['bag'])
            # The bag is in the run's directory, whichever cell recorded it, and reads back
            # with the mcap library.
            assert bag.parent == tmp_path / directory / 'bags' / spec.id
            with open(next(bag.glob('*.mcap')), 'rb') as stream:
                topics = {channel.topic for _, channel, _ in make_reader(stream).iter_messages()}
            assert {'/joint_states', '/sim/belt_state', '/experiment/reference'} <= topics
    # Each local cell logs under the run's logs; a Ray actor on its own node's directory.
    assert all((tmp_path / 'two' / 'logs' / f'cell_{i}' / 'sim.log').exists() for i in (0, 1))
    print(json.dumps({spec.id: outcome(one[spec.id]) for spec in SPECS}))


def processes_writing_into(directory: Path) -> list[int]:
    """Processes whose standard output is a file under `directory` (a node's log)."""
    pids = []
    for entry in Path('/proc').iterdir():
        try:
            if entry.name.isdigit() and os.readlink(entry / 'fd' / '1').startswith(
                    str(directory)):
                pids.append(int(entry.name))
        except OSError:  # gone, or not ours to read
            pass
    return pids


@pytest.mark.timeout(120)
def test_a_cell_that_does_not_come_up_leaves_no_node_running(planned, tmp_path):
    # A wait for the sim that cannot be met: the cell's start fails, as it would with a sim
    # that never comes up, and every node it started is stopped.
    settings = replace(planned.cell_settings(), run_dir=tmp_path,
                       timing=replace(planned.cell_settings().timing, service_timeout=0.0))
    cell = settings.make_cell(0)
    with pytest.raises(CellTimeout, match='the sim and the controller in lockstep'):
        cell.start()
    logs = tmp_path / 'logs' / 'cell_0'
    assert {path.stem for path in logs.glob('*.log')} == {
        'sim', 'hybrid_controller', 'simulated_operator', 'recorder'}
    assert processes_writing_into(logs) == []
    assert cell.client is None and cell.graph.processes == {}
