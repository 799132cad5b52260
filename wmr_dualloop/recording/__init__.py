"""Recording runs to MCAP (ROS 2 profile, as rosbag2 writes it) and reading them back.

- :mod:`.schema`: complete message definitions and official type hashes of installed types;
- :mod:`.writer`: :class:`~.writer.Recorder`, ROS-free, (topic, type, QoS, bytes, times) -> MCAP;
- :mod:`.recover`: an unfinished file (recorder killed) -> a finished one;
- :mod:`.reader`: a recording -> (topic, message) pairs, with clear errors for bad files;

The ROS side is :mod:`wmr_dualloop.nodes.recorder_node`: ``RecorderNode`` (the executable) and
``TopicRecorder`` (the same recording for any node, e.g. the launcher's observer).
"""

from ..interfaces import TOPICS, recorded_qos

# Relative topic name -> (message type, QoS the publishers offer: 'reliable', 'latched' =
# reliable and transient-local, 'best_effort'): every topic of the graph's interface but the
# observers' receipts (`received`: a recorder would record its own). Recorded by default, and
# subscribed with the matching request before any publisher appears, so that a run started
# right after the recorder loses nothing.
GRAPH_TOPICS = {name: (topic.type, recorded_qos(name)) for name, topic in TOPICS.items()
                if name != 'received'}
