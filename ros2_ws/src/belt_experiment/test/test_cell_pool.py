"""The order cells take a stage's episodes in: the corrected (longer) ones first, each part
as given, so a policy's episodes still come one after another."""

from belt_experiment.cell import EpisodeSpec
from belt_experiment.cell_pool import dispatch_order
from belt_experiment.results import CONDITIONS


def held_out_stage(seeds: range) -> list[EpisodeSpec]:
    """Condition-major, as Experiment.evaluate builds it."""
    return [EpisodeSpec(f'{condition}_{seed}', condition, seed, index,
                        operator=condition == 'human',
                        policy=f'{condition}.safetensors' if condition.startswith('bc') else None)
            for condition in CONDITIONS for index, seed in enumerate(seeds)]


def test_corrected_episodes_go_first_and_each_part_keeps_its_order():
    specs = [EpisodeSpec(f'bench_{seed}', 'human' if i % 2 else 'offline', seed, i,
                         operator=bool(i % 2)) for i, seed in enumerate(range(201, 209))]
    assert [spec.seed for spec in dispatch_order(specs)] == [202, 204, 206, 208,
                                                             201, 203, 205, 207]


def test_a_held_out_stage_keeps_each_policy_together():
    specs = held_out_stage(range(1001, 1011))
    ordered = dispatch_order(specs)
    assert sorted(ordered, key=specs.index) == specs  # the same 50, none twice
    assert [spec.condition for spec in ordered[:10]] == ['human'] * 10
    # A cell restarts its policy server when the policy changes: as often as before.
    changes = sum(a.policy != b.policy for a, b in zip(ordered, ordered[1:]))
    assert changes == sum(a.policy != b.policy for a, b in zip(specs, specs[1:])) == 3


def test_a_stage_without_the_person_is_left_as_it_is():
    specs = [spec for spec in held_out_stage(range(1001, 1004)) if not spec.operator]
    assert dispatch_order(specs) == specs
