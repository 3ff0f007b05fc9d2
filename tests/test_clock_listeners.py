"""On sim time the cell's nodes that know the time otherwise do not hear /clock through
rclpy's time source, which would wake each of them 500 times a sim second in the fast
lockstep: the controller (its clock is the stamp of the newest joint state its loop took),
the operator (it acts on its inputs' stamps) and the recorder (its intake takes /clock
while it records). What else they subscribe to stays."""

from conftest import wait_until

from belt_common.process_graph import NodeProcess

# (package, executable, node name, a publisher the node creates after rclpy's time source
# subscribed, a subscription it keeps)
NODES = [
    ('hybrid_controller', 'hybrid_controller', 'hybrid_controller', '/diagnostics',
     '/clockless/reference'),
    ('hybrid_controller', 'simulated_operator', 'simulated_operator',
     '/simulated_operator/intended_correction',
     '/sim/truth'),
    ('demo_recorder', 'recorder', 'recorder', '/recorder/progress', None),
]


def test_on_sim_time_the_controller_operator_and_recorder_do_not_hear_clock(ros_node, tmp_path):
    processes = [NodeProcess(package, executable,
                             {'use_sim_time': True, 'topics.reference': '/clockless/reference'}
                             if executable != 'recorder' else
                             {'use_sim_time': True, 'output_dir': str(tmp_path / 'bags')},
                             log_path=tmp_path / f'{executable}.log').start()
                 for package, executable, *_ in NODES]
    try:
        def subscriptions(name: str) -> set[str]:
            return {topic for topic, _ in
                    ros_node.get_subscriber_names_and_types_by_node(name, '/')}

        def announced(name: str, publisher: str) -> bool:
            # A node's endpoints are announced together, in the order it created them: once
            # this later publisher shows, so would the time source's /clock subscription.
            try:
                return publisher in {topic for topic, _ in
                                     ros_node.get_publisher_names_and_types_by_node(name, '/')}
            except Exception:  # noqa: BLE001 - rclpy's NodeNameNonExistentError: not yet
                return False

        for _, executable, name, publisher, _ in NODES:
            assert wait_until(lambda: announced(name, publisher), 30.0, ros_node), \
                (tmp_path / f'{executable}.log').read_text()
        for _, _, name, _, kept in NODES:
            heard = subscriptions(name)
            assert '/clock' not in heard, (name, heard)
            if kept is not None:
                assert kept in heard, (name, heard)
    finally:
        codes = [process.stop() for process in processes]
    assert codes == [0, 0, 0]
