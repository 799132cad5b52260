"""ROS parameters declared from the configuration dataclasses, one to one.

Each node's parameters are the leaf fields of a few config dataclasses, each under a prefix
(:data:`NODE_SECTIONS`): the node's own core config (``MotionConfig`` for ``lmpc``, ...), the
shared sections it needs (``model.``, ``trajectory.``, ``timing.``) and a small node-only
config (mode, duration, ...). :class:`ParameterSet` does, for one node:

1. at start-up, refuses any parameter override (from ``--params-file``, ``-p`` or the
   ``parameter_overrides`` of the constructor) that is not a parameter of any of the package's
   nodes (the ``/**`` section reaches every node, so another node's names are allowed), and
   builds the dataclasses from the overrides with :func:`core.config.build`, so a bad value
   fails with the core's message naming the parameter, the value and the allowed range;
2. declares every field with a descriptor: the spec's description and allowed values, a
   floating-point or integer range where both bounds exist, ``read_only`` unless the spec is
   ``live``;
3. validates a live change by building the dataclasses with the new values (rejecting with
   the ConfigError text as reason) and, once rclpy has set them, hands the rebuilt configs to
   the node's ``apply`` callback.
"""


from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)

from ..core.config import (SHARED_SECTIONS, ScenarioConfig, build, parameter_specs,
                           read_parameter_file)
from ..core.errors import ConfigError
from ..core.force_controller import ForceConfig
from ..core.link import RelayConfig
from ..core.motion_controller import MotionConfig
from ..core.identification import IdentifySection
from ..core.node_settings import (ForceNodeConfig, IdentifyNodeConfig, LinkNodeConfig,
                                  LmpcNodeConfig, PlantNodeConfig)
from ..live.settings import BridgeSettings


def _shared(*names):
    return [(f'{name}.', SHARED_SECTIONS[name]) for name in names]


# node name -> {key: (prefix, config class)}; the keys name the configs handed to the node:
# 'own' its core config, 'node' its node settings, and the shared sections it reads.
def _sections(own, settings, *shared):
    return {'own': ('', own), 'node': ('', settings), **dict(zip(shared, _shared(*shared)))}


NODE_SECTIONS = {
    'lmpc': _sections(MotionConfig, LmpcNodeConfig, 'model', 'trajectory', 'timing', 'frames'),
    'force_controller': _sections(ForceConfig, ForceNodeConfig, 'model', 'timing', 'frames'),
    'plant_sim': _sections(ScenarioConfig, PlantNodeConfig, 'model', 'trajectory', 'timing',
                           'frames'),
    'link': _sections(RelayConfig, LinkNodeConfig, 'timing', 'frames'),
    'identify': _sections(IdentifySection, IdentifyNodeConfig, 'model', 'frames'),
    # Not part of the experiment's configuration: its own settings only (declare_config).
    'foxglove_bridge': {'own': ('', BridgeSettings)},
}

# Parameters rclpy declares or reads by itself.
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
ROS_PREFIXES = ('qos_overrides.',)


def declared_names(node_name):
    """Every parameter name ``node_name`` declares from its configs, in declaration order."""
    return [name for prefix, cls in NODE_SECTIONS[node_name].values()
            for name, _, _ in parameter_specs(cls, prefix)]


def known_names():
    """Every parameter of any of the package's nodes."""
    return {name for node in NODE_SECTIONS for name in declared_names(node)}


def check_known(names, where):
    """Raise ConfigError naming every entry of ``names`` no node of the package declares."""
    known = known_names()
    unknown = sorted(n for n in names if n not in known and n not in ROS_PARAMETERS
                     and not n.startswith(ROS_PREFIXES))
    if unknown:
        raise ConfigError(f'unknown parameter(s) for {where}: {", ".join(unknown)} (not a '
                          f'parameter of any node: {", ".join(NODE_SECTIONS)})')


def overrides_from_file(path, node_name, extra=None):
    """``parameter_overrides`` for ``node_name`` from a parameter file read with the core's
    loader (the ``/**`` section, then the node's), then ``extra`` (dotted name -> value).

    What ``--params-file`` gives a node, for building nodes in-process (tests, tools).
    """
    from rclpy.parameter import Parameter
    values = {}
    if path:
        sections = read_parameter_file(path)
        values.update(sections['shared'])
        values.update(sections[node_name])
    values.update(extra or {})
    return [Parameter(name, value=list(v) if isinstance(v, tuple) else v)
            for name, v in values.items()]


def _python(value):
    """A parameter value as the core expects it (arrays as lists)."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    return list(value)


def build_configs(node_name, values):
    """``{key: config}`` of ``node_name`` from dotted ``values``; ConfigError on a bad one."""
    configs = {}
    for key, (prefix, cls) in NODE_SECTIONS[node_name].items():
        flat = {name: _python(v) for name, v in values.items() if name.startswith(prefix)}
        configs[key] = build(cls, flat, prefix)
    return configs


def _descriptor(name, value, record):
    allowed = record.allowed()
    if record.length is not None and record.kind is str:
        constraints = f'{record.length} distinct names'
    elif record.length is not None:
        constraints = f'{record.length} numbers, each in {allowed}'
    elif record.kind in (bool, str) and record.choices is None:
        constraints = record.kind.__name__
    else:
        constraints = allowed
    descriptor = ParameterDescriptor(
        name=name, description=record.doc, additional_constraints=constraints,
        read_only=not record.live)
    if isinstance(value, tuple) and value and isinstance(value[0], str):
        descriptor.type = ParameterType.PARAMETER_STRING_ARRAY
    elif isinstance(value, bool):
        descriptor.type = ParameterType.PARAMETER_BOOL
    elif isinstance(value, int):
        descriptor.type = ParameterType.PARAMETER_INTEGER
        if record.lo is not None and record.hi is not None:
            descriptor.integer_range = [IntegerRange(
                from_value=int(record.lo), to_value=int(record.hi), step=1)]
    elif isinstance(value, float):
        descriptor.type = ParameterType.PARAMETER_DOUBLE
        if record.lo is not None and record.hi is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(record.lo), to_value=float(record.hi), step=0.0)]
    elif isinstance(value, str):
        descriptor.type = ParameterType.PARAMETER_STRING
    else:
        descriptor.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    return descriptor


def _ros_value(value):
    if not isinstance(value, tuple):
        return value
    return [v if isinstance(v, str) else float(v) for v in value]


class ParameterSet:
    """The declared parameters of one node and the configs built from them.

    ``check`` (optional) is called with the configs at start-up and on every change, and may
    raise ConfigError for constraints across configs; ``apply`` (set later with
    :meth:`on_change`) receives the configs after an accepted change.
    """

    def __init__(self, node, node_name, check=None):
        self.node = node
        self.node_name = node_name
        self._check = check
        self._apply = None
        where = node.get_fully_qualified_name()
        overrides = node._parameter_overrides   # --params-file, -p and parameter_overrides
        check_known(overrides, where)
        values = {name: p.value for name, p in overrides.items()}
        self.configs = build_configs(node_name, values)
        if check is not None:
            check(self.configs)
        self.names = []
        for prefix, cls in NODE_SECTIONS[node_name].values():
            config = self.configs_by_class(cls)
            for name, value, record in parameter_specs(config, prefix):
                node.declare_parameter(name, _ros_value(value),
                                       _descriptor(name, value, record), ignore_override=True)
                self.names.append(name)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._changed)

    def configs_by_class(self, cls):
        """The built config of class ``cls``."""
        return next(c for c in self.configs.values() if type(c) is cls)

    def on_change(self, apply):
        """Call ``apply(configs)`` after every accepted change."""
        self._apply = apply

    def values(self, changes=()):
        """Dotted name -> current value, with ``changes`` (rclpy Parameters) applied."""
        values = {name: self.node.get_parameter(name).value for name in self.names}
        values.update({p.name: p.value for p in changes})
        return values

    def _validate(self, changes):
        mine = [p for p in changes if p.name in self.names]
        if not mine:
            return SetParametersResult(successful=True)
        try:
            configs = build_configs(self.node_name, self.values(mine))
            if self._check is not None:
                self._check(configs)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _changed(self, changes):
        if not any(p.name in self.names for p in changes):
            return
        self.configs = build_configs(self.node_name, self.values())
        if self._apply is not None:
            self._apply(self.configs)


def declare_config(node, cls, prefix=''):
    """Declare the fields of the config class ``cls`` as read-only parameters of ``node``
    (descriptors as for the control nodes) and return the config built from the node's
    overrides: a node's own settings that are not part of the experiment's parameter file
    (e.g. the Foxglove bridge's). A bad value raises ConfigError naming it; overrides of other
    names (the ``/**`` section of a shared file) are left alone."""
    values = {name: _python(p.value) for name, p in node._parameter_overrides.items()
              if name.startswith(prefix)}
    config = build(cls, values, prefix)
    for name, value, record in parameter_specs(config, prefix):
        node.declare_parameter(name, _ros_value(value), _descriptor(name, value, record),
                               ignore_override=True)
    return config
