"""A campaign: controllers x scenario families x seeds, read from a YAML spec file.

The spec (``config/campaigns/*.yaml``; docs/campaigns.md has the whole story)::

    parameter_file: ../paper.yaml    # ROS parameter file every run starts from; relative
                                     # paths are taken from the spec file's folder
    duration: 60.0                   # simulated seconds per run (> 10: the metrics window
                                     # and the steady-state peak start at 10 s)
    runs_per_cell: 20                # seeds first_seed .. first_seed + runs_per_cell - 1
    first_seed: 0                    #   of every (family, controller) cell (default 0)
    failure:                         # optional
      bounds:                        # metric: largest value of a run that did not fail
        max_position_error_after_10s_m: 0.5      # (the default bounds)
    controllers:                     # a name and overrides: section -> dotted parameters
      - name: lmpc-triggered
        overrides: {lmpc: {controller: lmpc-triggered}}
    families:
      - name: model-mismatch
        description: the true robot is not the model   # optional
        runs_per_cell: 20            # optional: this family's own count and first seed
        first_seed: 0
        parameters:                  # section -> dotted parameter -> value or distribution
          plant_sim:
            plant.model.mass: {relative_uniform: [0.7, 1.3]}

Sections are those of :func:`~wmr_dualloop.core.config.load_experiment_config`'s
``overrides``: ``shared`` (the ``/**`` section) and the node names (``lmpc``,
``force_controller``, ``plant_sim``). Parameters may be nested mappings or dotted keys, as in
the parameter file; a family value is a fixed value or a distribution
(:mod:`.distributions`). A run's configuration is the parameter file, then the controller's
overrides, then the family's values drawn for the run's seed.

Loading checks the spec (unknown keys, bad distributions, duplicate names) and then builds
the configuration of every run, so a parameter that does not exist or a drawn value out of
range stops the campaign before anything runs, with the loader's own :class:`ConfigError`
message and the family, controller and seed it came from.

A run is identified by :func:`run_key`, a hash of what its resolved configuration changes
from the defaults, its seed, its duration and :data:`~.store.RESULTS_VERSION`: two runs with
the same key are the same run, and a parameter added at its default keeps every key.
"""

import dataclasses
import functools
import hashlib
import json
import os
import typing

import yaml

from ..core.config import ExperimentConfig, NODE_CONFIGS, load_experiment_config, \
    read_parameter_file
from ..core.errors import ConfigError
from .distributions import KINDS, parse
from .store import RESULTS_VERSION
from .summary import DEFAULT_BOUNDS, metric_names

SECTIONS = ('shared', *NODE_CONFIGS)
METRICS_START = 10.0    # compute_metrics' window and steady-state peak start here [s]

_TOP_KEYS = ('parameter_file', 'duration', 'runs_per_cell', 'first_seed', 'failure',
             'controllers', 'families', 'description')
_CONTROLLER_KEYS = ('name', 'overrides')
_FAMILY_KEYS = ('name', 'description', 'parameters', 'runs_per_cell', 'first_seed')


@dataclasses.dataclass(frozen=True)
class Run:
    """One run: a family's values for a seed under a controller's configuration."""

    family: str
    controller: str
    seed: int
    duration: float
    overrides: dict      # section -> dotted parameter -> value: the controller's, the family's
    sampled: dict        # section -> dotted parameter -> value drawn or fixed by the family
    sections: dict       # section -> every dotted parameter (file + overrides): the task
    config: ExperimentConfig
    key: str


@dataclasses.dataclass(frozen=True)
class Campaign:
    """A loaded, checked spec and every run it names, cell by cell."""

    path: str
    parameter_file: str
    duration: float
    bounds: dict
    controllers: tuple   # names, in spec order
    families: tuple      # names, in spec order
    runs: tuple


def run_key(config, seed, duration):
    """Hash (hex) of what ``config`` changes from the defaults, the seed, the duration and
    the results version: a finished run's result is kept under it."""
    payload = {'changed': changed_parameters(config), 'seed': seed, 'duration': duration,
               'results_version': RESULTS_VERSION}
    text = json.dumps(payload, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def changed_parameters(config, default=None):
    """``{dotted field: value}`` of the fields of the dataclass ``config`` whose value is not
    ``default``'s (default: the defaults of its class); a field ``default`` lacks (one added
    since) is compared with its own default."""
    default = _defaults(type(config)) if default is None else default
    changed = {}
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        base = getattr(default, field.name) if hasattr(default, field.name) \
            else _field_default(field)
        if dataclasses.is_dataclass(value):
            nested = changed_parameters(value, base if dataclasses.is_dataclass(base) else None)
            changed.update({f'{field.name}.{name}': v for name, v in nested.items()})
        elif _text(value) != _text(base):
            changed[field.name] = value
    return changed


@functools.lru_cache(maxsize=None)
def _defaults(cls):
    return cls()


def _field_default(field):
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return dataclasses.MISSING


def _text(value):
    # JSON text: a tuple equals its list, nan its nan
    return json.dumps(value, sort_keys=True, default=repr)


def require_mapping(where, value, allowed=None):
    """``value`` if it is a mapping with keys among ``allowed`` (any, when None), else
    ConfigError naming ``where``."""
    if not isinstance(value, dict):
        raise ConfigError(f'{where}: expected a mapping, got {value!r}')
    unknown = sorted(set(value) - set(allowed)) if allowed is not None else []
    if unknown:
        raise ConfigError(f'{where}: unknown key(s) {", ".join(map(str, unknown))}; expected '
                          f'{", ".join(allowed)}')
    return value


def require_integer(where, value, lo):
    """``value`` if it is an integer of at least ``lo``, else ConfigError naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise ConfigError(f'{where}={value!r}: expected an integer >= {lo}')
    return value


def _sections(where, value):
    """Check ``section -> parameters``; return ``section -> {dotted: value}``."""
    sections = {}
    for section, params in require_mapping(where, value or {}).items():
        if section not in SECTIONS:
            raise ConfigError(f'{where}: unknown section {section!r}; expected '
                              f'{", ".join(SECTIONS)}')
        sections[section] = _flat_values(f'{where}.{section}', params)
    return sections


def _flat_values(where, params):
    """Dotted keys of nested parameters, keeping distribution mappings whole."""
    flat = {}
    for key, value in require_mapping(where, params or {}).items():
        if isinstance(value, dict) and not (len(value) == 1 and next(iter(value)) in KINDS):
            flat.update({f'{key}.{k}': v for k, v in _flat_values(f'{where}.{key}',
                                                                  value).items()})
        else:
            flat[str(key)] = value
    return flat


def _named(where, items, keys):
    if not isinstance(items, list) or not items:
        raise ConfigError(f'{where}: expected a non-empty list')
    names = []
    for i, item in enumerate(items):
        require_mapping(f'{where}[{i}]', item, keys)
        name = item.get('name')
        if not isinstance(name, str) or not name:
            raise ConfigError(f'{where}[{i}]: needs a name')
        if name in names:
            raise ConfigError(f'{where}[{i}]: name {name!r} given twice')
        names.append(name)
    return items


def configured_value(config, section, key):
    """The value of ``section``'s dotted ``key`` in ``config``."""
    if section == 'shared':
        obj = config
    else:
        hints = typing.get_type_hints(ExperimentConfig)
        obj = getattr(config, next(name for name, cls in hints.items()
                                   if cls is NODE_CONFIGS[section]))
    for part in key.split('.'):
        if not dataclasses.is_dataclass(obj) or not hasattr(obj, part):
            raise ConfigError(f'{section}.{key}: relative distributions need a parameter of '
                              'the headless configuration')
        obj = getattr(obj, part)
    return obj


def _merged(base, overrides):
    sections = {name: dict(values) for name, values in base.items()}
    for section, values in overrides.items():
        sections[section].update(values)
    return sections


def _config(where, sections):
    try:
        return load_experiment_config(None, sections)
    except ConfigError as exc:
        raise ConfigError(f'{where}: {exc}') from None


def _cell_runs(where, family, controller, base, duration):
    """Every run of one (family, controller) cell; ``base`` is the controller's
    ``(sections, config)``."""
    base_sections, base_config = base
    runs = []
    for seed in range(family['first_seed'], family['first_seed'] + family['runs_per_cell']):
        sampled = {section: {key: dist.sample(seed, f'{section}:{key}',
                                              configured_value(base_config, section, key)
                                              if dist.relative else None)
                             for key, dist in params.items()}
                   for section, params in family['parameters'].items()}
        overrides = {section: {**controller['overrides'].get(section, {}),
                               **sampled.get(section, {})}
                     for section in SECTIONS
                     if section in controller['overrides'] or section in sampled}
        sections = _merged(base_sections, overrides)
        config = _config(f'{where}: family {family["name"]!r}, controller '
                         f'{controller["name"]!r}, seed {seed}', sections)
        runs.append(Run(family['name'], controller['name'], seed, duration, overrides,
                        sampled, sections, config, run_key(config, seed, duration)))
    return runs


def _bounds(where, failure):
    bounds = require_mapping(f'{where}.bounds', failure.get('bounds', DEFAULT_BOUNDS))
    known = metric_names()
    for metric, bound in bounds.items():
        if metric not in known:
            raise ConfigError(f'{where}.bounds: unknown metric {metric!r}')
        if isinstance(bound, bool) or not isinstance(bound, (int, float)):
            raise ConfigError(f'{where}.bounds.{metric}={bound!r}: expected a number')
    return {metric: float(bound) for metric, bound in bounds.items()}


def campaign_from_mapping(document, where, base_dir):
    """The :class:`Campaign` of a parsed spec; ``where`` names it in errors and relative
    paths are taken from ``base_dir``."""
    require_mapping(where, document, _TOP_KEYS)
    for key in ('parameter_file', 'duration', 'runs_per_cell', 'controllers', 'families'):
        if key not in document:
            raise ConfigError(f'{where}: missing {key}')
    duration = document['duration']
    if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
            or not duration > METRICS_START:
        raise ConfigError(f'{where}: duration={duration!r}: expected seconds > '
                          f'{METRICS_START:g} (the metrics window starts there)')
    runs_per_cell = require_integer(f'{where}.runs_per_cell', document['runs_per_cell'], 1)
    first_seed = require_integer(f'{where}.first_seed', document.get('first_seed', 0), 0)
    failure = require_mapping(f'{where}.failure', document.get('failure') or {}, ('bounds',))
    bounds = _bounds(f'{where}.failure', failure)
    controllers = [{'name': item['name'],
                    'overrides': _sections(f'{where}.controllers[{i}].overrides',
                                           item.get('overrides'))}
                   for i, item in enumerate(_named(f'{where}.controllers',
                                                   document['controllers'], _CONTROLLER_KEYS))]
    families = []
    for i, item in enumerate(_named(f'{where}.families', document['families'], _FAMILY_KEYS)):
        at = f'{where}.families[{i}]'
        parameters = _sections(f'{at}.parameters', item.get('parameters'))
        families.append({
            'name': item['name'],
            'runs_per_cell': require_integer(f'{at}.runs_per_cell',
                                             item.get('runs_per_cell', runs_per_cell), 1),
            'first_seed': require_integer(f'{at}.first_seed',
                                          item.get('first_seed', first_seed), 0),
            'parameters': {section: {key: parse(f'{at}.parameters.{section}.{key}', value)
                                     for key, value in params.items()}
                           for section, params in parameters.items()}})
    parameter_file = os.path.abspath(os.path.join(base_dir, str(document['parameter_file'])))
    base = read_parameter_file(parameter_file)
    runs = []
    for controller in controllers:
        sections = _merged(base, controller['overrides'])
        config = _config(f'{where}: controller {controller["name"]!r}', sections)
        for family in families:
            runs += _cell_runs(where, family, controller, (sections, config), float(duration))
    return Campaign(where, parameter_file, float(duration), bounds,
                    tuple(c['name'] for c in controllers), tuple(f['name'] for f in families),
                    tuple(runs))


def read_spec_file(path):
    """The YAML document of the spec file at ``path``; ConfigError naming the file when it
    cannot be read or parsed."""
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except OSError as exc:
        raise ConfigError(f'cannot read {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path} is not valid YAML: {" ".join(str(exc).split())}') from None


def load_campaign(path):
    """Read, check and expand the spec file at ``path`` into a :class:`Campaign`."""
    return campaign_from_mapping(read_spec_file(path), path,
                                 os.path.dirname(os.path.abspath(path)))
