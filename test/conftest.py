"""Shared fixtures: a private ROS domain per test, localhost discovery, an in-process graph."""

import itertools
import os
import socket
import time

import pytest

CONFIG = os.path.join(os.path.dirname(__file__), '..', 'config', 'paper.yaml')
_COUNTER = itertools.count()


def unique_domain_id():
    """A ROS_DOMAIN_ID (1..230) unlikely to be used by another test or process here."""
    return 1 + (os.getpid() * 7 + 37 * next(_COUNTER) + int(time.time())) % 230


def domain_env(domain_id):
    """This process's environment on ROS domain ``domain_id``, discovering on this host only
    (for a ROS subprocess)."""
    return dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


@pytest.fixture
def ros_env(monkeypatch):
    """:func:`domain_env` of a domain of its own, set in this process's environment too."""
    env = domain_env(unique_domain_id())
    for name in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE'):
        monkeypatch.setenv(name, env[name])
    return env


def spin_until(executor, condition, timeout=60.0, max_iterations=2_000_000):
    """spin_once until ``condition()``; False when the wall time or iterations run out."""
    deadline = time.monotonic() + timeout
    for _ in range(max_iterations):
        if condition():
            return True
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return condition()


def free_port():
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


class InProcessGraph:
    """The real node classes and the launcher's observer in one executor.

    A fresh Context per graph (own domain id), nodes built with ``context=`` and
    ``parameter_overrides=`` (from the YAML through the core's loader, or with
    ``params_file`` through rcl's own ``--params-file``), a SingleThreadedExecutor and bounded
    ``spin_once`` loops. Each node gets what the launcher would set for a graph of ``nodes``
    run with ``settings`` (:mod:`wmr_dualloop.tools.graph`; default: lockstep on simulated
    time, the nodes' own durations), then ``extra`` and ``remaps`` (node -> values, -> ``-r``
    arguments).
    """

    def __init__(self, config=CONFIG, *, settings=None, extra=None, namespace=None,
                 params_file=False, nodes=('lmpc', 'force_controller', 'plant_sim'),
                 remaps=None):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from wmr_dualloop.core.config import load_experiment_config
        from wmr_dualloop.nodes.parameters import overrides_from_file
        from wmr_dualloop.tools import graph
        from wmr_dualloop.tools.observer import make_observer
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        loaded = load_experiment_config(config)
        settings = settings or graph.RunSettings(duration=0.0)
        sections = graph.node_overrides(settings, loaded, {}, nodes)
        self.context = Context()
        args = ['--ros-args', '--params-file', config] if params_file else None
        rclpy.init(context=self.context, args=args, domain_id=unique_domain_id())
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = {}
        try:
            classes = _node_classes()
            for name in nodes:
                values = dict(sections[f'/**/{name}']['ros__parameters'])
                values.update((extra or {}).get(name, {}))
                node_remaps = [*graph.node_remaps(name, nodes, loaded),
                               *(remaps or {}).get(name, [])]
                overrides = overrides_from_file(None if params_file else config, name, values)
                node = classes[name](context=self.context, namespace=namespace,
                                     parameter_overrides=overrides,
                                     cli_args=['--ros-args', *node_remaps] if node_remaps
                                     else None)
                self.nodes[name] = node
                self.executor.add_node(node)
            self.observer = make_observer(self.context, namespace)
            self.executor.add_node(self.observer)
        except Exception:
            self.close()
            raise

    def spin_until(self, condition, timeout=60.0, max_iterations=2_000_000):
        """:func:`spin_until` on the graph's executor."""
        return spin_until(self.executor, condition, timeout, max_iterations)

    def run(self, duration, timeout=120.0):
        """Spin until the plant has answered ``duration`` s and the observer has it all."""
        plant = self.nodes['plant_sim']
        finished = self.spin_until(lambda: plant.done, timeout)
        self.spin_until(lambda: False, timeout=0.3)   # drain what is still queued
        return finished

    def close(self):
        import rclpy
        for node in list(self.nodes.values()) + [getattr(self, 'observer', None)]:
            if node is not None:
                self.executor.remove_node(node)
                node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def _node_classes():
    from wmr_dualloop.nodes.force_controller_node import ForceControllerNode
    from wmr_dualloop.nodes.link_node import LinkNode
    from wmr_dualloop.nodes.lmpc_node import LmpcNode
    from wmr_dualloop.nodes.plant_sim_node import PlantSimNode
    return {'lmpc': LmpcNode, 'force_controller': ForceControllerNode,
            'plant_sim': PlantSimNode, 'link': LinkNode}


@pytest.fixture
def graph_factory():
    """Build :class:`InProcessGraph` objects; all are shut down at teardown."""
    graphs = []

    def make(*args, **kwargs):
        graph = InProcessGraph(*args, **kwargs)
        graphs.append(graph)
        return graph
    yield make
    for graph in graphs:
        graph.close()
