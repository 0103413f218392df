"""The registry of models: the one place that knows every dynamics model deltarod offers.

Each model is a :class:`~deltarod.models.model.Model` (``registry.Model``): its name (what a user types), a one-line
description (for help texts), the kind of model it is (for reports), whether it is exact, its switches, the engines it
runs on, the optional modules it needs, and its functions: the Delta form ``(params, trajectory, fix) -> TorqueTerms``,
the robot form ``(robot, motion, fix) -> TorqueTerms`` for any loaded robot, or both. Every command, report, study,
control and viz path asks the registry (:func:`get`, :func:`names`, :func:`models`, :func:`for_delta`,
:func:`for_robot`) instead of a list of its own.

The exact model is called ``reference`` (:data:`EXACT`). Its former names ``exact`` and ``all four`` are refused
by :func:`get` with a one-line hint naming it (:data:`RENAMED`), so that an old command does not silently change
meaning. ("all four" remains the label of the ladder's rung "the paper's model with all four switches", which
equals the reference to round-off; that rung is the paper model, not a model of its own.)

Models come from three places (docs/architecture.md, "Adding a model"; docs/own-model.md, "Writing a model as a
plug-in"):

* deltarod's own, registered in code below (:func:`register`);
* **plug-ins**: the entry points of the group :data:`GROUP` (``deltarod.models``) of every installed package, loaded
  once, on the first :func:`names`, :func:`models`, or :func:`get` of a name not registered in code
  (:func:`load_plugins`; a command that runs a built-in model does not read the entry points). Each loads to a ``Model``
  (registered under its own name) or to a plain function (made a model named by its entry point,
  :func:`deltarod.models.model.from_function`). A plug-in that fails to load is one line (a :class:`PluginWarning`,
  kept in :func:`plugin_problems`) and the others, and the built-in models, are there as before; the same object
  found twice (two entry points naming it, or a model that registers itself when its module is imported) is
  registered once;
* **a reference** ``module:function`` (or ``path/to/file.py:function``) given as a model's name: :func:`get` imports
  the module (this runs its code, as any import does: give only modules you trust) and registers what it names.

This module is the one of the models' layer that imports by name (``importlib``; tests/test_architecture.py).

deltarod's own models are not declared as entry points in pyproject.toml: they must be there when deltarod runs from
a source checkout (``PYTHONPATH=src``), which has no installed metadata, and an installed copy's metadata may belong
to another checkout. Declaring them would do no harm (the same object is registered once), but would add nothing.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import DeltarodError, cut, shown
from ..core.params import Params
from ..core.terms import TorqueTerms
from ..core.trajectories import Trajectory
from ..robots.generic.description import RobotDescription
from . import five_bar_lumped, four_axis, mujoco_reference, paper_model, reference
from .model import PLUGIN_KIND, Model, TermsFunction, TorquesFunction, from_function  # noqa: F401  (registry.Model)

#: The name of the exact model.
EXACT = "reference"
#: Names a model had before; :func:`get` refuses them with a hint naming the new one.
RENAMED = {"exact": EXACT, "all four": EXACT}
#: The entry-point group of plug-in models.
GROUP = "deltarod.models"


class PluginWarning(UserWarning):
    """A plug-in model that could not be loaded (one line: the entry point and its error)."""


_MODELS: dict[str, Model] = {}


def register(model: Model, replace: bool = False) -> Model:
    """Add ``model`` to the registry (offered from then on by every command, report and analysis that lists the
    models, after those already registered). A name taken already, or a former name (:data:`RENAMED`), is refused
    unless ``replace``. Returns the model."""
    if not model.name or model.name != model.name.strip() or "," in model.name:
        raise DeltarodError(f"a model's name must be non-empty text without commas or outer spaces, got {shown(model.name)}")
    if model.name in RENAMED:
        raise DeltarodError(f"the model name {shown(model.name)} is the former name of {RENAMED[model.name]!r}")
    if model.name in _MODELS and not replace:
        raise DeltarodError(f"a model named {shown(model.name)} is registered already")
    _MODELS[model.name] = model
    return model


def unregister(name: str) -> Model:
    """Take the model ``name`` out of the registry (for tests and plug-ins); returns it."""
    return _MODELS.pop(get(name).name)


def registered(name: str) -> Model | None:
    """The model registered under ``name`` so far (deltarod's own, or a plug-in loaded already), or None; no
    plug-in is loaded for it."""
    return _MODELS.get(name)


def get(name: str) -> Model:
    """The model called ``name``: one registered already (deltarod's own) as it is; else the plug-ins are loaded
    first (:func:`load_plugins`), and a name ``module:function`` (or ``path/file.py:function``) not registered yet is
    imported and registered (:func:`from_reference`). An unknown name, or a former one, is one line naming the
    choices. (A built-in model is found without reading the installed packages' entry points: a plug-in cannot
    take a built-in model's name, so the answer is the same; the scan costs milliseconds per hundred installed
    packages of every command's start-up.)"""
    if name in _MODELS:
        return _MODELS[name]
    load_plugins()
    if name in _MODELS:
        return _MODELS[name]
    if name in RENAMED:
        raise DeltarodError(f"the model {name!r} is now called {RENAMED[name]!r}")
    if ":" in name:
        return from_reference(name)
    raise DeltarodError(f"unknown model {shown(name)}; expected one of {', '.join(_MODELS)}, or module:function")


def models() -> tuple[Model, ...]:
    """Every registered model, in registration order (plug-ins loaded first)."""
    load_plugins()
    return tuple(_MODELS.values())


def names() -> tuple[str, ...]:
    """The names of every registered model, in registration order (plug-ins loaded first)."""
    return tuple(m.name for m in models())


def for_delta() -> tuple[Model, ...]:
    """The models that apply to the Delta (those with the Delta form ``terms``), in registration order."""
    return tuple(m for m in models() if m.terms is not None)


def for_robot(description: RobotDescription) -> tuple[Model, ...]:
    """The models that apply to the loaded robot ``description`` (robot form, and ``applies`` says yes), in
    registration order; :meth:`Model.reason` says why another does not."""
    return tuple(m for m in models() if m.reason(description) is None)


def help_text() -> str:
    """``name: description`` of every model, for a command's help."""
    return "; ".join(f"{m.name}: {m.description}" for m in models())


# --------------------------------------------------------------------------------- plug-ins
_LOADED: list[bool] = []  # [True] once the entry points were read
_PROBLEMS: list[str] = []


def plugin_problems() -> tuple[str, ...]:
    """One line per plug-in model that could not be loaded (entry point and error), in the order met."""
    return tuple(_PROBLEMS)


def _problem(message: str) -> None:
    _PROBLEMS.append(message)
    warnings.warn(message, PluginWarning, stacklevel=3)


def _entry_points() -> tuple[importlib.metadata.EntryPoint, ...]:
    try:
        return tuple(importlib.metadata.entry_points(group=GROUP))
    except Exception as exc:  # noqa: BLE001 - a broken installed package's metadata must not break the built-in models
        _problem(
            f"the plug-in models of the entry-point group {GROUP} could not be listed: {type(exc).__name__}: {cut(str(exc), 200)}"
        )
        return ()


def load_plugins() -> tuple[str, ...]:
    """Load the plug-in models of the entry-point group :data:`GROUP`, once (later calls do nothing); returns
    :func:`plugin_problems`. An entry point loads to a :class:`Model` (registered under its own name, or passed over
    if that very object is registered already) or to a plain function (a model named by the entry point,
    :func:`deltarod.models.model.from_function`). A plug-in that fails (an import error, a wrong signature, a name
    taken) is one line and is left out; the others are loaded."""
    if _LOADED:
        return plugin_problems()
    _LOADED.append(True)  # before loading: a plug-in that asks the registry while it is imported sees the built-ins
    seen: set[tuple[str, str]] = set()
    for ep in _entry_points():
        if (ep.name, ep.value) in seen:  # one package seen twice on the path
            continue
        seen.add((ep.name, ep.value))
        source = f"entry point {ep.name} = {ep.value}"
        try:
            obj = ep.load()
        except Exception as exc:  # noqa: BLE001 - the plug-in's own code: one line, the others still load
            _problem(f"plug-in model {source} (group {GROUP}) not loaded: {type(exc).__name__}: {cut(str(exc), 200)}")
            continue
        try:
            _add(obj, ep.name, source)
        except DeltarodError as exc:
            text = str(exc).removeprefix(source + ": ")  # (the source is said once)
            _problem(f"plug-in model {source} (group {GROUP}) not loaded: {text}")
    return plugin_problems()


def _add(obj: Any, name: str, source: str) -> Model:
    """Register what a plug-in names: a :class:`Model` as it is (the same object registered already: that one), a
    plain function as a model called ``name``."""
    if isinstance(obj, Model):
        if _MODELS.get(obj.name) is obj:
            return obj
        return register(obj)
    return register(from_function(obj, name, source))


def _import(module: str, name: str) -> Any:
    """The module ``module`` (a dotted name, or a path ending in ``.py``), imported: its code runs."""
    try:
        if not module.endswith(".py"):
            return importlib.import_module(module)
        path = Path(module)
        if not path.is_file():
            raise DeltarodError(f"model {name!r}: no file {module}")
        stem = path.stem
        if stem in sys.modules and getattr(sys.modules[stem], "__file__", None) != str(path.resolve()):
            raise DeltarodError(f"model {name!r}: a module named {stem!r} is imported already; rename {module}")
        spec = importlib.util.spec_from_file_location(stem, path.resolve())
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[stem] = mod  # (dataclasses and pickling look modules up there)
        try:
            spec.loader.exec_module(mod)
        except BaseException:
            sys.modules.pop(stem, None)
            raise
        return mod
    except DeltarodError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's module: its failure is one line naming it
        hint = " (is it installed, or on PYTHONPATH?)" if isinstance(exc, ModuleNotFoundError) else ""
        raise DeltarodError(f"model {name!r}: cannot import {module}: {type(exc).__name__}: {cut(str(exc), 200)}{hint}") from None


def from_reference(name: str) -> Model:
    """The model a reference ``module:function`` names (``module`` a dotted module name or a ``.py`` file; the
    part after the last ``:`` an attribute, dotted for a nested one), registered: a plain function as a model
    called ``name``, a :class:`Model` under its own name. Importing the module runs its code."""
    module, _, attr = name.rpartition(":")
    if not module or not attr:
        raise DeltarodError(f"model {shown(name)}: expected module:function (a module and a function in it)")
    obj: Any = _import(module, name)
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise DeltarodError(f"model {name!r}: {module} has no {attr!r}")
        obj = getattr(obj, part)
    return _add(obj, name, f"{'file' if module.endswith('.py') else 'module'} {module}")


# --------------------------------------------------------------------------------- the built-in models
def _reference_terms(params: Params, traj: Trajectory, fix: frozenset[str]) -> TorqueTerms:
    return reference.build(params).terms(traj)


def _reference_torques(params: Params, traj: Trajectory, fix: frozenset[str]) -> np.ndarray:
    return reference.build(params).torques(traj)


def _reference_robot(robot, motion, fix: frozenset[str]) -> TorqueTerms:
    """Any loaded robot's exact terms (:class:`deltarod.models.generic.Robot`)."""
    return robot.terms(motion)


def paper_terms(params: Params, traj: Trajectory, fix: frozenset[str]) -> TorqueTerms:
    """The paper's model (Zhang et al.): its terms with the switches ``fix``. A function of the plug-in form
    ``(params, traj, fix)`` with its ``switches`` attribute: ``--model deltarod.models.registry:paper_terms`` is the
    same model as ``paper``."""
    return paper_model.terms(params, traj, fix)


def traditional_terms(params: Params, traj: Trajectory, fix: frozenset[str]) -> TorqueTerms:
    """The traditional model of the paper's eq. (39): the paper's model without the rod. A function of the plug-in
    form ``(params, traj, fix)``: ``--model deltarod.models.registry:traditional_terms`` is the ``traditional`` model."""
    return paper_model.terms(params, traj, rod=False)


paper_terms.switches = tuple(paper_model.SWITCHES)  # type: ignore[attr-defined]  # the plug-in protocol's attribute


def _traditional_torques(params: Params, traj: Trajectory, fix: frozenset[str]) -> np.ndarray:
    return paper_model.torques(params, traj, rod=False)


def _mujoco_terms(params: Params, traj: Trajectory, fix: frozenset[str]) -> TorqueTerms:
    return mujoco_reference.terms(params, traj)


def _mujoco_torques(params: Params, traj: Trajectory, fix: frozenset[str]) -> np.ndarray:
    return mujoco_reference.torques(params, traj)


def _builtins() -> tuple[Model, ...]:
    return (
        Model(
            EXACT,
            "the exact model, Pinocchio's closed loop",
            "exact (Pinocchio closed loop)",
            _reference_terms,
            exact=True,
            engines=("pinocchio",),
            torques=_reference_torques,
            paper_switches=frozenset(paper_model.SWITCHES),
            generic=_reference_robot,
            samplewise=True,
        ),
        Model(
            "paper",
            "Zhang et al.'s model (its switches make some of its choices exact)",
            "paper's model",
            paper_terms,
            switches=tuple(paper_model.SWITCHES),
            paper_switches=frozenset(),
            samplewise=True,
        ),
        Model(
            "traditional",
            "the paper's Delta model without the telescopic rod (eq. 39)",
            "paper's model without the rod (eq. 39)",
            traditional_terms,
            torques=_traditional_torques,
            samplewise=True,
        ),
        Model(
            "mujoco",
            "the exact model computed with MuJoCo (needs deltarod[mujoco])",
            "exact (MuJoCo)",
            _mujoco_terms,
            exact=True,
            engines=("mujoco",),
            needs=("mujoco",),
            torques=_mujoco_torques,
            load=mujoco_reference.import_mujoco,
            samplewise=True,
        ),
    )


#: deltarod's own models (registered in code, see the module's docstring).
REFERENCE, PAPER, TRADITIONAL, MUJOCO = (register(m) for m in _builtins())
#: The five-bar's lumped-mass model (docs/example-robots.md): a model of another robot, in the robot form only.
FIVE_BAR_LUMPED = register(
    Model(
        "five-bar-lumped",
        "the planar five-bar's lumped-mass model (distal links' masses at their joints, their rotation neglected)",
        "lumped-mass model (Codourey's rule)",
        generic=five_bar_lumped.robot_terms,
        applies=five_bar_lumped.applies,
        switches=five_bar_lumped.SWITCHES,
    )
)
#: The four-axis Delta's simplified model (docs/specification.md#the-fourth-axis): the paper's model on motors 1-3 (its
#: switches), the tool's axis as one rigid body on motor 4; the robot form only (the four-axis robot is any robot's path).
FOUR_AXIS_SIMPLE = register(
    Model(
        "four-axis-simple",
        "the four-axis Delta: the paper's model on motors 1-3, tau4 = (I_m4 + I_tool + I_l1_ax + I_l2_ax) psi4'' + friction",
        "paper's model + a rigid tool axis",
        generic=four_axis.simple_terms,
        applies=four_axis.applies,
        switches=tuple(paper_model.SWITCHES),
    )
)
