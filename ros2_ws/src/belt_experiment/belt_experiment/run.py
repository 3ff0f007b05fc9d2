"""A run's output directory and its record (`run.json`): the stages it has completed, with
their artefacts and times, and its episodes' records, so a rerun resumes where it stopped."""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

RUN_FILE = 'run.json'
# The stages --from-run takes from another run.
TRAINING_STAGES = ('identify', 'offline_paths', 'demonstrations', 'train')


class StageFailed(RuntimeError):
    def __init__(self, stage: str, cause: str) -> None:
        self.stage, self.cause = stage, cause
        super().__init__(f'stage {stage!r} failed: {cause}')


def log(message: str) -> None:
    print(f'[experiment] {message}', flush=True)


@dataclass(frozen=True)
class HeldOut:
    """The unseen task instances: truth seeds first_seed .. first_seed + count - 1."""
    first_seed: int
    count: int

    @property
    def seeds(self) -> list[int]:
        return list(range(self.first_seed, self.first_seed + self.count))

    def episode_id(self, seed: int, condition: str) -> str:
        return f'held_out_{seed}_{condition}'


class Run:
    """One run's output directory and its record of completed stages (`run.json`)."""

    def __init__(self, output_dir: Path, mode: str, fresh: bool, held_out: HeldOut) -> None:
        self.dir = output_dir
        if fresh and output_dir.exists():
            shutil.rmtree(output_dir)
        output_dir.mkdir(parents=True, exist_ok=True)
        self.path = output_dir / RUN_FILE
        self.record = (json.loads(self.path.read_text()) if self.path.exists()
                       else {'mode': mode, 'stages': {}})
        if self.record['mode'] != mode:
            raise StageFailed('start', f'{output_dir} holds a {self.record["mode"]!r} run; '
                              f'use --fresh or another --output-dir for mode {mode!r}')
        if self.record.get('held_out') != asdict(held_out):
            # Other unseen instances than the last run's: evaluated (their episodes are new
            # ids) and reported again; the other instances' episodes stay on disk.
            for stage in ('evaluate', 'report'):
                self.record['stages'].pop(stage, None)
            self.record['held_out'] = asdict(held_out)
            self._save()

    def done(self, stage: str) -> bool:
        return self.record['stages'].get(stage, {}).get('status') == 'done'

    def artefacts(self, stage: str) -> dict:
        return self.record['stages'][stage]['artefacts']

    def mark(self, stage: str, status: str, seconds: float, **fields) -> None:
        previous = self.record['stages'].get(stage, {})
        self.record['stages'][stage] = {
            'status': status, 'seconds': round(previous.get('seconds', 0.0) + seconds, 2),
            **fields}
        self._save()

    def _save(self) -> None:
        temporary = self.path.with_suffix('.tmp')
        temporary.write_text(json.dumps(self.record, indent=2))
        temporary.replace(self.path)

    def episode_path(self, episode_id: str) -> Path:
        return self.dir / 'episodes' / f'{episode_id}.json'

    def episode(self, episode_id: str) -> dict:
        return json.loads(self.episode_path(episode_id).read_text())

    def take_training_from(self, source_dir: Path) -> None:
        """Stages 1-4 as the run in `source_dir` finished them, with its demonstrations'
        episode records (their bags stay where they are)."""
        source = json.loads((source_dir / RUN_FILE).read_text())
        if source['mode'] != self.record['mode']:
            raise StageFailed('start', f'{source_dir} holds a {source["mode"]!r} run, this '
                              f'one is {self.record["mode"]!r}')
        missing = [s for s in TRAINING_STAGES
                   if source['stages'].get(s, {}).get('status') != 'done']
        if missing:
            raise StageFailed('start', f'{source_dir} has not finished {missing}')
        for stage in TRAINING_STAGES:
            self.record['stages'][stage] = {**source['stages'][stage], 'from_run':
                                            str(source_dir)}
        self.record['stages'].pop('evaluate', None)
        self.record['stages'].pop('report', None)
        (self.dir / 'episodes').mkdir(exist_ok=True)
        for episode_id in source['stages']['demonstrations']['artefacts']['episodes']:
            shutil.copyfile(source_dir / 'episodes' / f'{episode_id}.json',
                            self.episode_path(episode_id))
        self._save()
