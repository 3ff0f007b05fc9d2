"""Episodes on several cells at once: worker processes on this machine, or Ray actors.

A cell is one copy of the episode graph (belt_experiment.cell.Cell) on a ROS domain of its
own (`domain_base + index`), with its own logs (`logs/cell_<index>/`). Episodes are
independent and each runs in lockstep on sim time from its own seeds, so which cell runs an
episode, and how many run at once, does not change its outcome.

- `LocalCells`: one worker process per cell (spawned, so each has its own rclpy and ROS
  domain), taking episodes from one queue, so a fast cell takes more of them.
- `RayCells`: one Ray actor per cell (`num_cpus=1`), on whatever node of the cluster Ray
  places it. The actor works in a directory of its own on its node; what an episode needs
  (the offline paths, the policy checkpoint) is sent to it and its bag comes back to the
  run's directory with its record (or, with a shared directory every node sees, the actor
  writes there and nothing is copied).
- Both hand the episodes out in `dispatch_order`: the longer ones first, so the stage does
  not end with one cell still running a long episode while the others have nothing left.

A node that dies, a service that fails or a dead worker fails that episode, naming the cell
and the cause; that cell stops, the others go on with the remaining episodes, and the
stage fails at the end with every failure listed: a rerun repeats only what is missing.
"""

from __future__ import annotations

import io
import multiprocessing
import os
import queue
import shutil
import socket
import tarfile
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from belt_client.timing import EpisodeTiming
from belt_common.ray_cluster import ray_cluster
from belt_experiment.cell import Cell, EpisodeSpec

# What a worker reports: ('up', cell, text), ('episode', cell, record),
# ('failed', cell, episode id, cause), ('done', cell, '').


@dataclass(frozen=True)
class CellSettings:
    """All a cell needs to run episodes of a run, picklable (it crosses to the workers)."""
    run_dir: Path
    planner_parameters: Path
    cell_parameters: Path | None
    timing: EpisodeTiming
    planner_overrides: dict
    offline_bag: Path
    base_T_pulley: np.ndarray   # the target pulley, where the policies are asked to go
    base_T_start: np.ndarray    # the gripper where every episode starts
    base_frame: str

    def make_cell(self, index: int) -> Cell:
        return Cell(self.run_dir, self.run_dir / 'logs' / f'cell_{index}',
                    self.planner_parameters, self.cell_parameters, self.timing,
                    self.planner_overrides)


def default_cell_count() -> int:
    """One cell per core the process may use: a cell keeps about 1.25 cores busy (the sim
    and the controller take turns; the recorder, the operator and the client run beside
    them), so fewer cells leave a core idle and more only share the same cores."""
    return max(1, len(os.sched_getaffinity(0)))


def dispatch_order(specs: list[EpisodeSpec]) -> list[EpisodeSpec]:
    """`specs` with the episodes the simulated person corrects first, each part in the
    order given (so a policy's episodes still run together).

    A corrected episode takes longer than one without the person (the simulated_operator
    joins the lockstep): handed out in any other order, one cell can be left with the long
    ones while the other idles. Longest first, the usual remedy, leaves the short episodes
    to fill in at the end (the measurements: docs/history/benchmarks.md)."""
    return sorted(specs, key=lambda spec: not spec.operator)


def domain_base() -> int:
    return int(os.environ.get('ROS_DOMAIN_ID', '0'))


# A cell keeps one core busy: its nodes' numerical libraries each on one thread. That also
# makes their arithmetic the same on every pool (Ray sets one thread for its workers, a
# local process would take one per core, and a sum split over threads comes out different
# in its last bits, which the belt's contacts grow into another episode).
SINGLE_THREADED = {'OMP_NUM_THREADS': '1', 'OPENBLAS_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1'}


def _enter_cell_environment(domain: int, shares_cores: bool) -> None:
    """The environment and the scheduling this process's cell's nodes inherit (before
    rclpy.init, and in the thread that starts them). `shares_cores`: other cells run on
    this machine's cores too (a cell alone keeps normal scheduling)."""
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ.update(SINGLE_THREADED)
    if shares_cores:
        _schedule_as_batch()


def _schedule_as_batch() -> None:
    """Run this thread, and the processes it starts, under Linux's SCHED_BATCH.

    A cell's nodes hand each sim step on to one another: the sim to the controller, the
    operator and the recorder, and back. When cells share the cores, each node so woken
    would preempt whatever node of another cell runs on its core, costing both of them a
    context switch and their caches; under SCHED_BATCH it waits until that one blocks or
    its slice ends, which in a lockstep is soon. The same share of the CPU (nice 0). Two
    cells on two cores finished the same episodes in 12 % less time (median of 11 pairs
    against normal scheduling, docs/BENCHMARKS.md). A cell alone is not helped: its woken
    node mostly finds an idle core, and it may wait behind its own helpers. Elsewhere than
    Linux, or refused: normal scheduling.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    except (AttributeError, OSError):
        pass


def _describe(error: BaseException) -> str:
    return str(error) or type(error).__name__


def _run_cell(settings: CellSettings, index: int, specs: Iterable[EpisodeSpec],
              report: Callable[[tuple], None]) -> None:
    """Run episodes on cell `index` until `specs` ends or the cell breaks."""
    cell = settings.make_cell(index)
    try:
        cell.start()
        graph = cell.graph
        report(('up', index, f'graph up: {list(graph.processes)} (pids {graph.pids()}); '
                f'logs in {graph.log_dir}'))
        for spec in specs:
            try:
                report(('episode', index, cell.episode(spec, settings.offline_bag,
                                                       settings.base_T_pulley,
                                                       settings.base_T_start,
                                                       settings.base_frame)))
            except Exception as error:  # the cell is broken: this episode fails, it stops
                report(('failed', index, spec.id, _describe(error)))
                return
    except Exception as error:
        report(('failed', index, '', f'cell did not start: {_describe(error)}'))
    finally:
        cell.stop()
        report(('done', index, ''))


def _worker_main(settings: CellSettings, index: int, domain: int, shares_cores: bool,
                 tasks, results) -> None:
    """A local worker process: one cell on ROS domain `domain`."""
    _enter_cell_environment(domain, shares_cores)

    def specs():
        while (spec := tasks.get()) is not None:
            yield spec
    try:
        _run_cell(settings, index, specs(), results.put)
    except KeyboardInterrupt:
        pass


class LocalCells:
    """`count` cells in worker processes of this machine."""

    def __init__(self, settings: CellSettings, count: int) -> None:
        self.settings, self.count = settings, count

    def run(self, specs: list[EpisodeSpec], on_message: Callable[[tuple], None]) -> None:
        context = multiprocessing.get_context('spawn')  # fresh interpreters: own rclpy
        tasks, results = context.Queue(), context.Queue()
        for spec in dispatch_order(specs):
            tasks.put(spec)
        for _ in range(self.count):
            tasks.put(None)
        workers = [context.Process(target=_worker_main, name=f'cell_{index}',
                                   args=(self.settings, index, domain_base() + index,
                                         self.count > 1, tasks, results))
                   for index in range(self.count)]
        for worker in workers:
            worker.start()
        running = set(range(self.count))
        try:
            while running:
                try:
                    message = results.get(timeout=1.0)
                except queue.Empty:
                    for index in list(running):
                        if not workers[index].is_alive():  # died without a word
                            running.discard(index)
                            on_message(('failed', index, '', f'worker process ended with '
                                        f'code {workers[index].exitcode}'))
                    continue
                if message[0] == 'done':
                    running.discard(message[1])
                on_message(message)
        finally:
            for worker in workers:
                worker.join(timeout=30.0)
                if worker.is_alive():
                    worker.kill()


class CellActor:
    """A Ray actor: one cell on the node Ray places it on (see RayCells). A cell given the
    run's inputs works in a directory of its own, removed when it stops, unless an episode
    failed there: then its logs stay for the user to read."""

    def __init__(self, settings: CellSettings, index: int, domain: int,
                 inputs: dict[str, bytes] | None) -> None:
        _enter_cell_environment(domain, shares_cores=True)  # a node's actors share its cores
        self.index, self.local = index, inputs is not None
        self.work, self.keep_work = None, False
        if self.local:
            # A directory of this node's own: the run's inputs written there, bags too.
            work = self.work = Path(tempfile.mkdtemp(prefix=f'belt_cell_{index}_'))
            for relative, data in inputs.items():
                (work / relative).parent.mkdir(parents=True, exist_ok=True)
                (work / relative).write_bytes(data)
            settings = replace(settings, run_dir=work,
                               planner_parameters=work / 'planner_parameters.yaml',
                               offline_bag=work / 'offline_paths')
        self.settings = settings
        self.cell = settings.make_cell(index)
        self.cell.start()
        graph = self.cell.graph
        self.up = (f'graph up on {socket.gethostname()}: {list(graph.processes)} (pids '
                   f'{graph.pids()}); logs in {graph.log_dir}')

    def describe(self) -> str:
        return self.up

    def episode(self, spec: EpisodeSpec, checkpoint: bytes | None) -> tuple[dict, bytes | None]:
        """The episode's record, and its bag as a tar archive when it was written here."""
        if checkpoint is not None:
            path = self.settings.run_dir / 'policies' / Path(spec.policy).name
            path.parent.mkdir(parents=True, exist_ok=True)
            if not path.exists():
                path.write_bytes(checkpoint)
            spec = replace(spec, policy=str(path))
        try:
            record = self.cell.episode(spec, self.settings.offline_bag,
                                       self.settings.base_T_pulley, self.settings.base_T_start,
                                       self.settings.base_frame)
        except Exception:
            self.keep_work = True
            raise
        if not self.local:
            return record, None
        bag_dir = self.settings.run_dir / 'bags' / spec.id
        archive = io.BytesIO()
        with tarfile.open(fileobj=archive, mode='w') as tar:
            tar.add(bag_dir, arcname=spec.id)
        shutil.rmtree(bag_dir)
        return record, archive.getvalue()

    def stop(self) -> None:
        self.cell.stop()
        if self.work is not None and not self.keep_work:
            shutil.rmtree(self.work, ignore_errors=True)


class RayCells:
    """`count` cells as Ray actors of the cluster at `address` ('auto', 'local' for a
    cluster of this machine started here, or an address). With `shared`, the run's
    directory is on a filesystem every node mounts: the actors work in it and nothing is
    copied."""

    def __init__(self, settings: CellSettings, count: int, address: str,
                 shared: bool = False) -> None:
        self.settings, self.count, self.address, self.shared = settings, count, address, shared

    def _inputs(self) -> dict[str, bytes]:
        inputs = {'planner_parameters.yaml': self.settings.planner_parameters.read_bytes()}
        bag = self.settings.offline_bag
        for path in bag.rglob('*'):
            if path.is_file():
                inputs[str(Path('offline_paths') / path.relative_to(bag))] = path.read_bytes()
        return inputs

    def run(self, specs: list[EpisodeSpec], on_message: Callable[[tuple], None]) -> None:
        with ray_cluster(self.address, local_cpus=self.count) as ray:
            self._run(ray, specs, on_message)

    def _run(self, ray, specs: list[EpisodeSpec], on_message: Callable[[tuple], None]) -> None:
        actor_class = ray.remote(num_cpus=1, max_restarts=0)(CellActor)
        inputs = None if self.shared else self._inputs()
        checkpoints = {}
        if not self.shared:
            for path in {spec.policy for spec in specs if spec.policy}:
                checkpoints[path] = ray.put(Path(path).read_bytes())
        actors = {index: actor_class.remote(self.settings, index, domain_base() + index,
                                            inputs)
                  for index in range(self.count)}
        try:
            for index, actor in list(actors.items()):
                try:
                    on_message(('up', index, ray.get(actor.describe.remote())))
                except (ray.exceptions.RayError, RuntimeError) as error:
                    on_message(('failed', index, '', f'cell did not start: '
                                f'{_describe(error)}'))
                    del actors[index]
            pending, running = dispatch_order(specs), {}  # future -> (cell, spec)
            while pending or running:
                busy = {index for index, _ in running.values()}
                for index in [i for i in actors if i not in busy]:
                    if not pending:
                        break
                    spec = pending.pop(0)
                    future = actors[index].episode.remote(spec, checkpoints.get(spec.policy))
                    running[future] = (index, spec)
                if not running:
                    break  # every cell has failed: the rest stays for a rerun
                [ready], _ = ray.wait(list(running), num_returns=1)
                index, spec = running.pop(ready)
                try:
                    record, archive = ray.get(ready)
                except ray.exceptions.RayError as error:  # its node or its worker died
                    on_message(('failed', index, spec.id, _describe(error)))
                    actors.pop(index, None)
                    continue
                if archive is not None:
                    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
                        tar.extractall(self.settings.run_dir / 'bags', filter='data')
                    record['bag'] = str(self.settings.run_dir / 'bags' / spec.id
                                        / Path(record['bag']).name)
                on_message(('episode', index, record))
        finally:
            for index, actor in actors.items():
                try:
                    ray.get(actor.stop.remote(), timeout=60)
                except ray.exceptions.RayError as error:
                    on_message(('failed', index, '', f'cell did not stop: {_describe(error)}'))
                on_message(('done', index, ''))


def describe_failures(failures: list[tuple[int, str, str]]) -> str:
    """`cell 1: node sim was killed by signal 9 (...) (episode held_out_5003_human); ...`"""
    return '; '.join(f'cell {cell}: {cause}' + (f' (episode {episode})' if episode else '')
                     for cell, episode, cause in failures)
