"""QoS profiles of the project's topics, one per kind of traffic."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Results that late joiners must still get (plans, descriptions): the last one, kept.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# High-rate state published reliably, so both control loops and recorders can match. The
# history is what a reliable subscriber that missed samples gets them again from: a
# recorder whose process is starved of the CPU for a moment misses every sample beyond what
# Fast DDS's shared-memory port holds (512 for all topics: 64 each at 8 topics), and Fast
# DDS resends on the publisher's heartbeat, every 3 s by default; by then a history of 10
# had long overwritten them (a frozen subscriber lost 83 of 150 per topic in 0.3 s), and
# one of 1000 still lost 25 in a 60 s run at 500 Hz. 5000 is 10 s at 500 Hz, 5 s of a
# lockstep at twice real time (docs/DEMO_RECORDER.md). It costs nothing per publish while
# the subscribers keep up (bench/dds_loss.py --publish-cost).
# The control loops' subscriptions stay depth 1, best effort: newest only.
STATE_PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.VOLATILE)
# A control loop wants only the newest state; an old sample is worse than none.
STATE_SUBSCRIBER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                  reliability=ReliabilityPolicy.BEST_EFFORT,
                                  durability=DurabilityPolicy.VOLATILE)
# Newest only, but delivered: joint commands to the driver, and a lockstep controller's
# inputs (in lockstep nothing newer comes before it answers, and a lost sample would make it
# answer a step on the last step's forces).
NEWEST_DELIVERED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                  reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = NEWEST_DELIVERED_QOS
# A lockstep participant's inputs (the person's pushes, the operator's view of the cell):
# every sample, in order, so what it does at a sim time never depends on which samples the
# middleware happened to deliver by then.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
