"""Damaged bags give clear errors naming the file and what is salvageable; recovery works."""

import shutil

import pytest
import yaml
from episode_bags import write_episode
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from demo_recorder.bag_reader import BagReadError, read_bag
from demo_recorder.recover_bag import main as recover_main
from demo_recorder.recovery import recover_bag

PER_TOPIC = 1000  # 2 s at 500 Hz
LATCHED = 2  # the plan and the target pulley, once each
MESSAGES = 5 * PER_TOPIC + LATCHED


def test_an_intact_bag_reads_completely_in_log_time_order(episode_bag):
    bag = read_bag(episode_bag)
    assert not bag.problems and not bag.notes and bag.footer_found
    assert bag.message_count == MESSAGES
    assert {t: info.message_count for t, info in bag.topics.items()} == {
        '/planner/path': 1, '/sim/target_pulley': 1, '/hybrid_controller/tool_pose': PER_TOPIC,
        '/hybrid_controller/correction': PER_TOPIC,
        '/force_torque_sensor_broadcaster/wrench': PER_TOPIC, '/joint_states': PER_TOPIC,
        '/clock': PER_TOPIC}
    times = [m.log_time_ns for m in bag.messages]
    assert times == sorted(times)
    assert bag.custom_data() == {'episode.operator': 'scripted'}
    assert bag.topics['/planner/path'].offered_qos_profiles.count('transient_local') == 1


def test_missing_metadata_yaml_reads_the_bare_mcap(episode_bag):
    (episode_bag / 'metadata.yaml').unlink()
    bag = read_bag(episode_bag)
    assert bag.message_count == MESSAGES and not bag.problems
    assert 'no metadata.yaml' in bag.notes[0] and 'episode_a_0.mcap' in bag.notes[0]
    # The episode metadata survive in the MCAP's own records.
    assert bag.custom_data()['episode.operator'] == 'scripted'
    assert read_bag(episode_bag / 'episode_a_0.mcap').message_count == MESSAGES


@pytest.mark.parametrize('fraction', [0.3, 0.6, 0.95])
def test_a_truncated_bag_is_refused_naming_the_file_and_the_salvage(episode_bag, fraction):
    mcap = episode_bag / 'episode_a_0.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * fraction)])
    with pytest.raises(BagReadError) as raised:
        read_bag(episode_bag)
    text = str(raised.value)
    assert str(mcap) in text and 'Salvageable' in text and 'recover_bag' in text
    salvaged = read_bag(episode_bag, allow_damaged=True)
    assert salvaged.damaged and salvaged.readable_bytes <= len(data) * fraction
    assert salvaged.message_count <= MESSAGES


def test_a_corrupt_chunk_is_skipped_and_reported(tmp_path):
    path = tmp_path / 'big'
    write_episode(path, seconds=8.0)  # several chunks
    mcap = path / 'big_0.mcap'
    data = bytearray(mcap.read_bytes())
    intact = read_bag(path)
    assert intact.complete_chunks >= 2
    with open(mcap, 'rb') as stream:
        first_chunk = make_reader(stream).get_summary().chunk_indexes[0]
    middle = first_chunk.chunk_start_offset + first_chunk.chunk_length // 2
    data[middle:middle + 64] = bytes(64)  # zeroes inside the first compressed chunk
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagReadError, match='damaged'):
        read_bag(path)
    damaged = read_bag(path, allow_damaged=True)
    assert any('chunk' in problem or 'garbled' in problem for problem in damaged.problems)
    assert 0 < damaged.message_count < intact.message_count


def test_not_an_mcap_and_nothing_there_are_clear_errors(tmp_path):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'bag_0.mcap').write_bytes(b'hello, not a bag')
    with pytest.raises(BagReadError, match='not an MCAP file'):
        read_bag(tmp_path / 'bag')
    with pytest.raises(BagReadError, match='no bag at'):
        read_bag(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagReadError, match='no metadata.yaml and 0 .mcap'):
        read_bag(tmp_path / 'empty')


def test_counts_disagreeing_with_metadata_yaml_are_damage(episode_bag):
    metadata = episode_bag / 'metadata.yaml'
    information = yaml.safe_load(metadata.read_text())
    information['rosbag2_bagfile_information']['message_count'] += 5
    metadata.write_text(yaml.safe_dump(information))
    with pytest.raises(BagReadError, match=f'lists {MESSAGES + 5} messages'):
        read_bag(episode_bag)


def test_an_interrupted_bag_recovers_up_to_its_last_flushed_chunk(tmp_path):
    path = tmp_path / 'crashed'
    writer = write_episode(path, seconds=2.0, flush_every=250)  # flushed every 0.5 s
    # The process dies here: no summary, no metadata.yaml. Copy what the disk holds.
    crashed = tmp_path / 'copy'
    shutil.copytree(path, crashed)
    writer.close()
    (crashed / 'crashed_0.mcap').rename(crashed / 'copy_0.mcap')
    assert not (crashed / 'metadata.yaml').exists()
    with pytest.raises(BagReadError, match='without its summary'):
        read_bag(crashed)

    report = recover_bag(crashed)
    assert report.messages == MESSAGES  # every message was in a flushed chunk
    assert report.original == crashed / 'copy_0.mcap.interrupted'
    assert report.original.is_file()  # the damaged file is kept
    bag = read_bag(crashed)
    assert not bag.problems and bag.message_count == MESSAGES
    custom = bag.custom_data()
    assert custom['episode.recovered'] == 'true' and custom['episode.outcome'] == 'interrupted'
    # The episode record written at the start survives; the custom_data given to the
    # writer would only have been written at close.
    assert custom['episode.path_id'] == '3' and custom['episode.seed'] == '42'
    with Reader(crashed) as reader:  # an independent reader agrees
        assert reader.message_count == MESSAGES
    assert recover_bag(crashed).original is None  # intact now: nothing more to do


def test_recover_bag_command_reports_and_fails_clearly(tmp_path, capsys):
    path = tmp_path / 'cut'
    write_episode(path, seconds=4.0, flush_every=500).close()  # 4 chunks
    mcap = path / 'cut_0.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    (path / 'metadata.yaml').unlink()
    assert recover_main([str(path)]) == 0
    assert 'recovered' in capsys.readouterr().out
    recovered = read_bag(path)
    assert 0 < recovered.message_count < 5 * 2000 + LATCHED
    (tmp_path / 'junk.mcap').write_bytes(b'\x89MCAP0\r\n')
    assert recover_main([str(tmp_path / 'junk.mcap')]) == 1
    assert 'nothing to recover' in capsys.readouterr().err
