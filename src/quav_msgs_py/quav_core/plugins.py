"""Finding the class a scenario names: a built-in, a ``package.module:Class`` path, or a name
registered through a Python entry point.

``controller.type`` and ``detector.type`` accept all three (quav_controller.factory,
quav_fault_detector.factory). A name that cannot be found, a module that does not import or
an object that is not a class is bad input: a ConfigError naming the key, raised before
anything runs.
"""

import importlib
import importlib.metadata
import re
import sys
from typing import Mapping

from quav_core.errors import ConfigError

# Entry-point groups a package registers its classes in (pyproject.toml:
# [project.entry-points."quav_ftc.controllers"] my_lqr = "my_pkg.lqr:LqrController").
CONTROLLER_GROUP = 'quav_ftc.controllers'
DETECTOR_GROUP = 'quav_ftc.detectors'

# The built-in names (quav_controller.factory.CONTROLLERS, quav_fault_detector.factory.
# DETECTORS hold their classes): what a scenario may name without any plugin.
BUILTIN_CONTROLLERS = ('nussbaum', 'nussbaum_sat', 'pid', 'afo')
BUILTIN_DETECTORS = ('observer',)

_PATH = re.compile(r'^[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*:[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)*$')
_NAME = re.compile(r'^[A-Za-z_][\w.-]*$')


def is_plugin_path(spec: str) -> bool:
    """True for a ``package.module:Class`` path (``Class`` may be ``Outer.Inner``)."""
    return bool(_PATH.match(spec))


def registered(group: str) -> dict[str, importlib.metadata.EntryPoint]:
    """The entry points of ``group`` installed in this environment, by name."""
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=group)}


def check_name(key: str, spec: object, builtins, group: str) -> None:
    """Raise ConfigError unless ``spec`` is a built-in name, a ``package.module:Class`` path
    (not imported here) or a name registered in ``group``: the scenario's own check, made
    when it loads, before any plugin is imported."""
    if isinstance(spec, str) and (spec in builtins or is_plugin_path(spec)
                                  or (_NAME.match(spec) and spec in registered(group))):
        return
    raise ConfigError(key, spec, describe_choices(builtins, group))


def describe_choices(builtins, group: str) -> str:
    """What ``key`` may hold: the built-ins, a path, the registered names."""
    names = sorted(registered(group))
    text = ', '.join(builtins) + ', a package.module:Class path'
    if names:
        text += ' or a name registered in ' + group + ' (' + ', '.join(names) + ')'
    else:
        text += f' or a name registered in the entry-point group {group}'
    return text


def _import_module(name: str):
    """``importlib.import_module``, and when the module is not found on sys.path, once more
    with the working directory on it (a script's sys.path starts with the script's folder,
    not the working directory: a plugin module beside the user, as uvicorn and gunicorn find
    ``module:app``)."""
    import os
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        top = name.split('.')[0]
        cwd = os.getcwd()
        if exc.name != top or cwd in sys.path or '' in sys.path:
            raise
        sys.path.append(cwd)
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError:
            sys.path.remove(cwd)
            raise exc from None


def load_class(key: str, spec: object, builtins: Mapping[str, type], group: str) -> type:
    """The class ``spec`` names for the scenario key ``key`` (e.g. 'controller.type')."""
    if not isinstance(spec, str) or not spec:
        raise ConfigError(key, spec, describe_choices(builtins, group))
    if spec in builtins:
        return builtins[spec]
    if is_plugin_path(spec):
        module_name, _, attr = spec.partition(':')
        try:
            module = _import_module(module_name)
        except ImportError as exc:
            raise ConfigError(key, spec, f'an importable module ({module_name} does not '
                              f'import: {exc})') from None
        except Exception as exc:       # a plugin's own module raising while it imports
            raise ConfigError(key, spec, f'a module that imports ({module_name} raised '
                              f'{type(exc).__name__}: {exc})') from None
        obj = module
        for part in attr.split('.'):
            if not hasattr(obj, part):
                raise ConfigError(key, spec, f'a class in {module_name} (it has no {attr})')
            obj = getattr(obj, part)
    elif _NAME.match(spec):
        points = registered(group)
        if spec not in points:
            raise ConfigError(key, spec, describe_choices(builtins, group))
        try:
            obj = points[spec].load()
        except Exception as exc:
            raise ConfigError(key, spec, f'an entry point that loads ({group} {spec} = '
                              f'{points[spec].value} raised {type(exc).__name__}: '
                              f'{exc})') from None
    else:
        raise ConfigError(key, spec, describe_choices(builtins, group))
    if not isinstance(obj, type):
        raise ConfigError(key, spec, f'a class (it names a {type(obj).__name__})')
    return obj


def import_roots(specs) -> list[str]:
    """The directories the ``package.module:Class`` paths among ``specs`` import from here
    (the parent of each top-level package or module found on this process's sys.path): the
    launcher puts them on its node processes' PYTHONPATH, so that a plugin this process
    imports (from the working directory, or a path a notebook added) imports there too."""
    import importlib.util
    import os
    roots: list[str] = []
    for spec in specs:
        if not (isinstance(spec, str) and is_plugin_path(spec)):
            continue
        top = spec.partition(':')[0].split('.')[0]
        try:
            found = importlib.util.find_spec(top)
        except (ImportError, ValueError):
            continue
        if found is None:
            continue
        if found.submodule_search_locations:
            where = os.path.dirname(os.path.abspath(list(found.submodule_search_locations)[0]))
        elif found.origin and os.path.isfile(found.origin):
            where = os.path.dirname(os.path.abspath(found.origin))
        else:
            continue
        if where not in roots:
            roots.append(where)
    return roots


def build(cls: type, key: str, kind: str, scenario, indices) -> object:
    """``cls(scenario, indices)``; anything but a ConfigError it raises is one naming ``key``."""
    try:
        return cls(scenario, tuple(indices))
    except ConfigError:
        raise
    except Exception as exc:
        raise ConfigError(key, kind, f'a class that builds from (scenario, indices) '
                          f'({type(exc).__name__}: {exc})') from None


def missing_members(cls: type, members: tuple[str, ...]) -> list[str]:
    """The names of ``members`` that ``cls`` lacks (methods, properties or attributes set
    on the class; attributes an instance sets are checked on the instance)."""
    return [name for name in members if not hasattr(cls, name)]
