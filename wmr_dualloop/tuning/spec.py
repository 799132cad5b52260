"""A tuning: named parameters of one campaign controller, searched over a training set of
seeds, judged by a robust statistic of the campaign's metrics (a YAML spec file).

The spec (``config/tuning/*.yaml``; docs/tuning.md has the whole story)::

    campaign: ../campaigns/robustness.yaml   # the parameter file, failure bounds, families and
                                             # controllers; relative to the spec's folder
    controller: kanayama                     # the campaign's entry whose overrides are tuned
    families: [model-mismatch, disturbance]  # of the campaign (default: all of them)
    training: {first_seed: 0, runs: 3, duration: 20.0}     # seeds of every family; seconds
    held_out: {first_seed: 1000, runs: 10, duration: 60.0}  # > 10 (the metrics' window)
    trials: 30                               # trials that count (a refused configuration does)
    sampler_seed: 0                          # the TPE sampler's seed
    objective:
      metric: rms_position_error_m           # a metric of the campaign's rows
      statistic: median                      # median, mean, max, or pNN (a percentile)
      across_families: geometric_mean        # of the families' statistics (default: pooled,
                                             #   the statistic over every run at once)
      failed_run_penalty: 0.01               # added per failed run (the campaign's criteria)
      torque_bound_penalty: 0.001            # added per run whose peak torque reaches
      torque_bound: 20.0                     #   this bound [N m] (default: its torque_limit)
    parameters:                              # section -> dotted parameter -> range
      lmpc:
        kanayama.k_x: {low: 1.0, high: 100.0, log: true}
        lmpc.prediction_horizon: {low: 10, high: 40, integer: true}
        lmpc.state_weights: [{low: 1.0, high: 1000.0, log: true}, {low: 1.0, high: 1000.0,
                             log: true}, 1.0]          # a vector: a range or a value each
        lmpc.discretisation: {choice: [midpoint, euler]}

The penalties are in the metric's units. A family without random parameters is the same run
for every seed, and counts once. Loading checks the spec (unknown or missing keys, a family
or controller the campaign does not have, a range the wrong way round, a log range through
zero) and builds the training runs at every parameter's low and high end, so a parameter
that does not exist, or a range outside the parameter's own, is refused before anything runs,
with the loader's message naming it.
"""

import copy
import dataclasses
import math
import os
import re

import yaml

from ..campaign.spec import (METRICS_START, SECTIONS, campaign_from_mapping, configured_value,
                             read_spec_file, require_integer, require_mapping)
from ..campaign.summary import metric_names
from ..core.errors import ConfigError

_TOP_KEYS = ('campaign', 'controller', 'families', 'training', 'held_out', 'trials',
             'sampler_seed', 'objective', 'parameters', 'description')
_SEED_KEYS = ('first_seed', 'runs', 'duration')
_OBJECTIVE_KEYS = ('metric', 'statistic', 'across_families', 'failed_run_penalty',
                   'torque_bound_penalty', 'torque_bound')
_RANGE_KEYS = ('low', 'high', 'log', 'integer')
STATISTICS = ('median', 'mean', 'max')
ACROSS_FAMILIES = ('pooled', 'geometric_mean')
_PERCENTILE = re.compile(r'p(\d{1,2})$')


@dataclasses.dataclass(frozen=True)
class Dimension:
    """One searched value: ``name`` (``section:parameter`` or ``section:parameter[i]``), a
    range ``low .. high`` (log-uniform with ``log``, integers with ``integer``) or ``choice``."""

    name: str
    low: object = None
    high: object = None
    log: bool = False
    integer: bool = False
    choice: tuple = None


@dataclasses.dataclass(frozen=True)
class Parameter:
    """A tuned parameter: ``section``, dotted ``key`` and its items: one :class:`Dimension`
    for a scalar, one per element (or a fixed value) for a vector."""

    section: str
    key: str
    items: tuple
    vector: bool

    def value(self, chosen):
        """The parameter's value from ``chosen`` (dimension name -> value)."""
        values = [chosen[item.name] if isinstance(item, Dimension) else item
                  for item in self.items]
        return values if self.vector else values[0]

    def end(self, which):
        """The dimensions' values at their low (``which`` 0) or high (1) end, a choice's first
        or last item."""
        return {d.name: d.choice[-which] if d.choice else (d.low, d.high)[which]
                for d in self.items if isinstance(d, Dimension)}


@dataclasses.dataclass(frozen=True)
class Objective:
    """How a trial's runs make one number to minimise."""

    metric: str = 'rms_position_error_m'
    statistic: str = 'median'
    across_families: str = 'pooled'
    failed_run_penalty: float = 0.0
    torque_bound_penalty: float = 0.0
    torque_bound: float = None


@dataclasses.dataclass(frozen=True)
class Seeds:
    """The seeds ``first_seed .. first_seed + runs - 1`` of every family, runs of
    ``duration`` s."""

    first_seed: int
    runs: int
    duration: float


@dataclasses.dataclass(frozen=True)
class TuningSpec:
    """A loaded, checked tuning spec."""

    path: str
    name: str            # the study's name: the spec file's, without .yaml
    campaign_path: str
    document: dict       # the campaign spec, parsed
    controller: str
    families: tuple
    training: Seeds
    held_out: Seeds
    trials: int
    sampler_seed: int
    objective: Objective
    parameters: tuple

    @property
    def dimensions(self):
        """Every searched :class:`Dimension`, in spec order."""
        return [d for p in self.parameters for d in p.items if isinstance(d, Dimension)]

    def overrides(self, chosen=None, parameters=None):
        """The controller's overrides (section -> parameters) with ``parameters`` (default:
        every tuned one) set from ``chosen`` (dimension name -> value); with ``chosen`` None,
        the campaign's own."""
        base = next(c for c in self.document['controllers'] if c['name'] == self.controller)
        overrides = copy.deepcopy(base.get('overrides') or {})
        if chosen is None:
            return overrides
        for parameter in self.parameters if parameters is None else parameters:
            # A dotted key after the entry's own (maybe nested) ones: it wins when flattened.
            overrides.setdefault(parameter.section, {})[parameter.key] = \
                parameter.value(chosen)
        return overrides

    def campaign(self, seeds, controllers):
        """The :class:`~wmr_dualloop.campaign.spec.Campaign` of ``controllers`` (name ->
        overrides) on the spec's families at ``seeds``."""
        document = dict(self.document, duration=seeds.duration, runs_per_cell=seeds.runs,
                        first_seed=seeds.first_seed,
                        controllers=[{'name': n, 'overrides': o} for n, o in controllers.items()],
                        families=[dict(f, first_seed=seeds.first_seed, runs_per_cell=seeds.runs)
                                  for f in self.document['families']
                                  if f['name'] in self.families])
        return campaign_from_mapping(document, self.path, os.path.dirname(self.campaign_path))

    def defaults(self):
        """Each dimension's value in the controller's configuration, or None when one is
        outside its range (then the defaults are not a trial)."""
        run = self.campaign(dataclasses.replace(self.training, runs=1),
                            {self.controller: self.overrides()}).runs[0]
        values = {}
        for parameter in self.parameters:
            value = configured_value(run.config, parameter.section, parameter.key)
            items = list(value) if parameter.vector else [value]
            for item, current in zip(parameter.items, items):
                if not isinstance(item, Dimension):
                    continue
                inside = current in item.choice if item.choice else \
                    item.low <= current <= item.high
                if not inside:
                    return None
                values[item.name] = current
        return values


def _number(where, value, lo=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or (lo is not None and value < lo):
        raise ConfigError(f'{where}={value!r}: expected a number' + (f' >= {lo:g}' if lo is not
                                                                     None else ''))
    return value


def _seeds(where, value):
    require_mapping(where, value, _SEED_KEYS)
    for key in _SEED_KEYS:
        if key not in value:
            raise ConfigError(f'{where}: missing {key}')
    duration = _number(f'{where}.duration', value['duration'])
    if not duration > METRICS_START:
        raise ConfigError(f'{where}.duration={duration!r}: expected seconds > '
                          f'{METRICS_START:g} (the metrics window starts there)')
    return Seeds(require_integer(f'{where}.first_seed', value['first_seed'], 0),
                 require_integer(f'{where}.runs', value['runs'], 1), float(duration))


def _objective(where, value):
    require_mapping(where, value, _OBJECTIVE_KEYS)
    metric = value.get('metric', Objective.metric)
    if metric not in metric_names():
        raise ConfigError(f'{where}.metric: unknown metric {metric!r}')
    statistic = value.get('statistic', Objective.statistic)
    if statistic not in STATISTICS and not _PERCENTILE.match(str(statistic)):
        raise ConfigError(f'{where}.statistic={statistic!r}: expected '
                          f'{", ".join(STATISTICS)} or pNN (a percentile, p90)')
    across = value.get('across_families', Objective.across_families)
    if across not in ACROSS_FAMILIES:
        raise ConfigError(f'{where}.across_families={across!r}: expected '
                          f'{" or ".join(ACROSS_FAMILIES)}')
    bound = value.get('torque_bound')
    return Objective(
        metric, statistic, across,
        float(_number(f'{where}.failed_run_penalty', value.get('failed_run_penalty', 0.0), 0)),
        float(_number(f'{where}.torque_bound_penalty', value.get('torque_bound_penalty', 0.0),
                      0)),
        None if bound is None else float(_number(f'{where}.torque_bound', bound, 0)))


def _dimension(where, name, value):
    if isinstance(value, dict) and set(value) == {'choice'}:
        if not isinstance(value['choice'], list) or not value['choice']:
            raise ConfigError(f'{where}: choice needs a non-empty list, got {value["choice"]!r}')
        return Dimension(name, choice=tuple(value['choice']))
    require_mapping(where, value, _RANGE_KEYS)
    for key in ('low', 'high'):
        if key not in value:
            raise ConfigError(f'{where}: missing {key} (or give {{choice: [...]}})')
    integer = bool(value.get('integer', False))
    check = (lambda w, v: require_integer(w, v, -2 ** 62)) if integer else _number
    low, high = check(f'{where}.low', value['low']), check(f'{where}.high', value['high'])
    if not low < high:
        raise ConfigError(f'{where}: needs low < high, got [{low!r}, {high!r}]')
    log = bool(value.get('log', False))
    if log and low <= 0:
        raise ConfigError(f'{where}: a log range needs low > 0, got {low!r}')
    return Dimension(name, low if integer else float(low), high if integer else float(high),
                     log, integer)


def _parameters(where, value):
    parameters = []
    if not isinstance(value, dict) or not value:
        raise ConfigError(f'{where}: expected section -> parameter -> range, got {value!r}')
    for section, params in value.items():
        if section not in SECTIONS:
            raise ConfigError(f'{where}: unknown section {section!r}; expected '
                              f'{", ".join(SECTIONS)}')
        if not isinstance(params, dict) or not params:
            raise ConfigError(f'{where}.{section}: expected parameter -> range')
        for key, spec in params.items():
            at, name = f'{where}.{section}.{key}', f'{section}:{key}'
            if isinstance(spec, list):
                items = tuple(_dimension(f'{at}[{i}]', f'{name}[{i}]', item)
                              if isinstance(item, dict) else item for i, item in enumerate(spec))
                if not any(isinstance(item, Dimension) for item in items):
                    raise ConfigError(f'{at}: nothing to tune (no range among {spec!r})')
                parameters.append(Parameter(section, str(key), items, True))
            else:
                parameters.append(Parameter(section, str(key), (_dimension(at, name, spec),),
                                            False))
    return tuple(parameters)


def tuning_from_mapping(document, path):
    """The :class:`TuningSpec` of a parsed spec read from ``path``."""
    require_mapping(path, document, _TOP_KEYS)
    for key in ('campaign', 'controller', 'training', 'held_out', 'trials', 'parameters'):
        if key not in document:
            raise ConfigError(f'{path}: missing {key}')
    campaign_path = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(path)),
                                                 str(document['campaign'])))
    try:
        with open(campaign_path, encoding='utf-8') as stream:
            campaign = yaml.safe_load(stream)
    except OSError as exc:
        raise ConfigError(f'{path}.campaign: cannot read {campaign_path}: '
                          f'{exc.strerror}') from None
    controllers = [c.get('name') for c in campaign.get('controllers') or []]
    controller = document['controller']
    if controller not in controllers:
        raise ConfigError(f'{path}.controller={controller!r}: not a controller of '
                          f'{document["campaign"]} ({", ".join(map(str, controllers))})')
    families = [f.get('name') for f in campaign.get('families') or []]
    chosen = document.get('families', families)
    if not isinstance(chosen, list) or not chosen:
        raise ConfigError(f'{path}.families: expected a non-empty list of family names')
    unknown = [f for f in chosen if f not in families]
    if unknown:
        raise ConfigError(f'{path}.families: {", ".join(map(str, unknown))} not in '
                          f'{document["campaign"]} ({", ".join(map(str, families))})')
    spec = TuningSpec(
        path, os.path.splitext(os.path.basename(path))[0], campaign_path, campaign, controller,
        tuple(chosen), _seeds(f'{path}.training', document['training']),
        _seeds(f'{path}.held_out', document['held_out']),
        require_integer(f'{path}.trials', document['trials'], 1),
        require_integer(f'{path}.sampler_seed', document.get('sampler_seed', 0), 0),
        _objective(f'{path}.objective', document.get('objective') or {}),
        _parameters(f'{path}.parameters', document['parameters']))
    few = dataclasses.replace(spec.training, runs=1)
    for parameter in spec.parameters:      # each range's ends, the others as configured
        for which in (0, 1):
            spec.campaign(few, {controller: spec.overrides(parameter.end(which), [parameter])})
    return spec


def load_tuning(path):
    """Read and check the tuning spec at ``path``."""
    return tuning_from_mapping(read_spec_file(path), path)
