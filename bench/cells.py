"""Benchmark the experiment's cells: the same 8 quick-mode episodes on 1 and on 2 local cells.

    source scripts/env.sh && python bench/cells.py --json out/bench/cells.json

A quick-mode run's identification and offline paths are made once (not timed); then 8
episodes (offline paths 0-7, the simulated person correcting every second one, truth seeds
201-208: below the held-out ranges) run on one cell and again on two, each cell a worker
process with its graph on a ROS domain of its own. Reports the episodes per minute of wall
time of both, the speed-up of two cells over one (the in-run baseline), and whether both
gave identical outcomes and tensions (to 1e-9 relative). The load average is reported
beside them, and each run's seconds until its last cell was up (`up_s_*_runs`).

The machine's own ceiling, measured in the same run: before each cells run, a pure-Python
loop is timed alone and as two copies at once, three times (`machine_speedup_2`: twice
the time alone over the time of the pair). A virtual machine's two cores need not give
twice one core's work (this one's gave 1.2-2.1 from one minute to the next), and two cells
cannot beat what two independent processes get; `cells_over_machine` is the cells'
speed-up over that ceiling.

`--rounds 2` runs them again in the other order (one, two, two, one): this machine's speed
drifts by tens of per cent within an hour, and the alternation cancels a steady drift. The
figures are then over all the runs (the speed-up: the one-cell runs' total time over the
two-cell runs'), with each run's time beside them; every run is compared with the first.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from bench_output import write_figures

from belt_experiment.cell import EpisodeSpec
from belt_experiment.cell_pool import LocalCells

if TYPE_CHECKING:
    from belt_experiment.experiment import Experiment

# About 2 s of one core's pure-Python work: the kind of work the cells' nodes do.
SPIN = 'x = 0\nfor i in range(15_000_000):\n    x += i\n'
PROBES = 3  # alone-then-pair measurements before each cells run

SPECS = [EpisodeSpec(f'bench_{seed}', 'human' if i % 2 else 'offline', seed, i,
                     operator=bool(i % 2)) for i, seed in enumerate(range(201, 209))]


def timed(experiment: Experiment, run_dir: Path, count: int) -> tuple[dict, float, float]:
    """The episodes' records, the run's wall seconds, and the seconds until the last of its
    cells was up (its graph started, the sim and the controller in lockstep)."""
    settings = replace(experiment.cell_settings(), run_dir=run_dir)
    records, failures, up = {}, [], []

    def on_message(message):
        if message[0] == 'episode':
            records[message[2]['id']] = message[2]
        elif message[0] == 'failed':
            failures.append(message)
        elif message[0] == 'up':
            up.append(time.monotonic() - began)
    began = time.monotonic()
    LocalCells(settings, count).run(list(SPECS), on_message)
    elapsed = time.monotonic() - began
    if failures:
        raise SystemExit(f'cells failed: {failures}')
    return records, elapsed, max(up)


def spin_seconds(copies: int) -> float:
    """Wall seconds until `copies` processes of SPIN started at once have all finished."""
    began = time.monotonic()
    processes = [subprocess.Popen([sys.executable, '-c', SPIN]) for _ in range(copies)]
    for process in processes:
        process.wait()
    return time.monotonic() - began


def machine_probe() -> tuple[float, float]:
    """Seconds of PROBES runs of SPIN alone and of PROBES pairs, alternating."""
    alone = pair = 0.0
    for _ in range(PROBES):
        alone += spin_seconds(1)
        pair += spin_seconds(2)
    return alone, pair


def outcome(record: dict) -> tuple:
    return (record['success'], record['peak_tension_n'], record['metrics']['tension_n'])


def largest_difference(one: dict, two: dict) -> float:
    """The largest relative difference of the episodes' tensions on 1 and on 2 cells (an
    episode started at another sim time differs in its last bits only; see
    tests/test_cells.py)."""
    return max(abs(a - b) / max(abs(a), abs(b), 1e-12)
               for s in SPECS for a, b in zip(outcome(one[s.id])[1:], outcome(two[s.id])[1:]))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True)
    parser.add_argument('--rounds', type=int, default=1,
                        help='rounds of one and two cells, in alternating order (default 1)')
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error('--rounds must be at least 1')
    # Here, not at the top: a cell's worker process imports this module again (the
    # multiprocessing spawn), and the experiment's module imports torch, which the worker of
    # the experiment itself (run from its console script) never does: 3-4 s of CPU more in
    # each cell's start, two of them at once on two cores.
    from belt_experiment.config import load_experiment_config
    from belt_experiment.experiment import Cells, Experiment
    from belt_experiment.run import HeldOut, Run
    work = Path(tempfile.mkdtemp(prefix='bench_cells_'))
    run = Run(work / 'run', 'quick', False, HeldOut(201, 1))
    experiment = Experiment(load_experiment_config(), 'quick', run, HeldOut(201, 1), Cells(1))
    for stage in ('identify', 'offline_paths'):
        run.mark(stage, 'done', 0.0, artefacts=getattr(experiment, stage)())
    load_before = os.getloadavg()
    runs: dict[int, list[tuple[dict, float, float]]] = {1: [], 2: []}
    probes = []
    for round_index in range(args.rounds):
        for count in ((1, 2) if round_index % 2 == 0 else (2, 1)):
            probes.append(machine_probe())
            records, seconds, up = timed(experiment, work / f'round{round_index}_{count}', count)
            runs[count].append((records, seconds, up))
            print(f'[bench] round {round_index + 1} of {args.rounds}: {count} cell(s), '
                  f'{len(records)} episodes in {seconds:.1f} s', flush=True)
    one_s, two_s = (sum(seconds for _, seconds, _ in runs[count]) for count in (1, 2))
    first = runs[1][0][0]
    others = [records for count in (1, 2) for records, _, _ in runs[count]][1:]
    difference = max(largest_difference(first, records) for records in others)
    machine_speedup = 2.0 * sum(alone for alone, _ in probes) / sum(pair for _, pair in probes)
    figures = {
        'episodes': len(SPECS),
        'rounds': args.rounds,
        'episodes_per_min_1': round(60.0 * len(SPECS) * args.rounds / one_s, 2),
        'episodes_per_min_2': round(60.0 * len(SPECS) * args.rounds / two_s, 2),
        'speedup_2_cells': round(one_s / two_s, 3),
        'identical': (all(first[s.id]['success'] == records[s.id]['success']
                          for records in others for s in SPECS) and difference <= 1e-9),
        'largest_relative_difference': difference,
        'machine_speedup_2': round(machine_speedup, 3),
        'machine_speedup_2_runs': [round(2.0 * alone / pair, 3) for alone, pair in probes],
        'cells_over_machine': round(one_s / two_s / machine_speedup, 3),
        'wall_s_1': round(one_s / args.rounds, 1), 'wall_s_2': round(two_s / args.rounds, 1),
        'wall_s_1_runs': [round(seconds, 1) for _, seconds, _ in runs[1]],
        'wall_s_2_runs': [round(seconds, 1) for _, seconds, _ in runs[2]],
        # Of them, until the run's last cell was up: its start, which one cell pays once
        # with a core to spare and two cells at once on the same two.
        'up_s_1_runs': [round(up, 1) for _, _, up in runs[1]],
        'up_s_2_runs': [round(up, 1) for _, _, up in runs[2]],
        'load_average_before': [round(x, 2) for x in load_before],
        'load_average_after': [round(x, 2) for x in os.getloadavg()],
        'cpus': len(os.sched_getaffinity(0)),
    }
    write_figures(args.json, figures)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
