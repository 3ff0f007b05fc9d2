"""Console script `identify`: fit the Hunt-Crossley belt model to pull-test samples.

    identify samples.csv --output hunt_crossley.yaml
    identify pull_bag/ --topic /sim/belt_state --output hunt_crossley.yaml

A CSV needs the columns `elongation_m`, `elongation_rate_mps` and `tension_n` (the sim's
pull test writes them, with `time_s`). A bag is read with rosbags: each
geometry_msgs/Vector3Stamped on the topic is one sample, x = elongation (m),
y = elongation rate (m/s), z = tension (N). The fit is printed; `--output` writes it as a
parameter file of node `planner` (`hunt_crossley.*`): `planner --ros-args --params-file
hunt_crossley.yaml` plans with the identified model.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from belt_planner.identification import (
    Identification,
    IdentificationError,
    fit_hunt_crossley,
    planner_parameters,
)

CSV_COLUMNS = ('elongation_m', 'elongation_rate_mps', 'tension_n')
DEFAULT_TOPIC = '/sim/belt_state'


class SampleError(ValueError):
    """Samples could not be read; names the file and the problem."""


def read_csv_samples(path: Path) -> np.ndarray:
    try:
        with path.open(newline='') as stream:
            reader = csv.DictReader(stream)
            missing = [c for c in CSV_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise SampleError(f'{path}: missing columns {missing}; found '
                                  f'{reader.fieldnames}')
            rows = [[float(row[c]) for c in CSV_COLUMNS] for row in reader]
    except OSError as error:
        raise SampleError(f'{path}: cannot read: {error}') from error
    except (TypeError, ValueError) as error:
        raise SampleError(f'{path}: a value is not a number: {error}') from error
    return np.array(rows, dtype=float).reshape(-1, 3)


def read_bag_samples(path: Path, topic: str) -> np.ndarray:
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore
    samples = []
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                raise SampleError(f'{path}: no topic {topic}; it has '
                                  f'{sorted({c.topic for c in reader.connections})}')
            for connection, _, raw in reader.messages(connections=connections):
                vector = reader.deserialize(raw, connection.msgtype).vector
                samples.append([vector.x, vector.y, vector.z])
    except AnyReaderError as error:
        raise SampleError(f'{path}: cannot read the bag: {error}') from error
    return np.array(samples, dtype=float).reshape(-1, 3)


def identify(samples_path: Path, topic: str = DEFAULT_TOPIC) -> Identification:
    """The Hunt-Crossley fit of a pull test's samples (a CSV file or a bag directory);
    SampleError or IdentificationError saying why there is none."""
    if not samples_path.exists():
        raise SampleError(f'{samples_path}: no such file or directory')
    samples = (read_bag_samples(samples_path, topic) if samples_path.is_dir()
               else read_csv_samples(samples_path))
    return fit_hunt_crossley(samples[:, 0], samples[:, 1], samples[:, 2])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('samples', type=Path, help='CSV file or bag directory')
    parser.add_argument('--topic', default=DEFAULT_TOPIC, help='bag topic of the samples')
    parser.add_argument('--output', type=Path,
                        help='write the fit here as a parameter file of node planner')
    args = parser.parse_args(argv)
    try:
        result = identify(args.samples, args.topic)
    except (SampleError, IdentificationError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(json.dumps(result.summary(), indent=2))
    if args.output:
        try:
            args.output.write_text(yaml.safe_dump(planner_parameters(result),
                                                  sort_keys=False))
        except OSError as error:
            print(f'error: cannot write {args.output}: {error}', file=sys.stderr)
            return 2
        print(f'wrote {args.output}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
