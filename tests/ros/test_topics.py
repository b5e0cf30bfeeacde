"""The names and QoS of ``rcdpr_ros.topics`` agree with the bag's (``rcdpr.execution.bag``).

The core imports no ROS, so the bag keeps the executor's topic names (absolute: as recorded in
the default namespace) and the QoS it records for a topic it is given no profile for; the nodes
take theirs from ``rcdpr_ros.topics``. Same names, same reliability / durability / depth.
"""

from rcdpr.execution import bag as B
from rcdpr_ros import topics as T


def _policy(p) -> str:
    return p.name.lower()


def test_the_bag_topics_are_the_nodes_topics():
    pairs = {B.TOPIC_PLAN: T.PLAN, B.TOPIC_REQUEST: T.EXIT_POINT_CHANGES,
             B.TOPIC_ACK: T.RECONFIGURATION_DONE, B.TOPIC_POSE: T.PLATFORM_POSE,
             B.TOPIC_JOINTS: T.CABLE_STATES, B.TOPIC_TRAJECTORY: T.CABLE_TRAJECTORY,
             B.TOPIC_VIOLATIONS: T.SETPOINT_VIOLATIONS}
    assert set(pairs) == set(B.EXECUTOR_TOPICS)
    for recorded, name in pairs.items():
        assert recorded == "/" + name


def test_the_bag_records_the_qos_the_nodes_offer():
    offered = {T.PLAN: T.LATCHED, T.EXIT_POINT_CHANGES: T.LATCHED, T.RECONFIGURATION_DONE: T.ACKS,
               T.PLATFORM_POSE: T.COMMANDS, T.CABLE_STATES: T.COMMANDS,
               T.CABLE_TRAJECTORY: T.LATCHED, T.SETPOINT_VIOLATIONS: T.CHECKS}
    assert set(offered) == set(B.EXECUTOR_QOS)
    for name, profile in offered.items():
        assert B.EXECUTOR_QOS[name] == (_policy(profile.reliability), _policy(profile.durability),
                                        profile.depth), name
