"""The registry of models: the one place that knows every dynamics model deltarod offers.

Each model is a :class:`Model`: its name (what a user types), a one-line description (for help texts), the kind
of model it is (for reports), whether it is exact, its switches, the engines it runs on, the optional modules it
needs, and a function computing its torque terms ``(params, trajectory, fix) -> TorqueTerms``. Every command,
report, study, control and viz path asks the registry (:func:`get`, :func:`names`, :func:`models`) instead of a
list of its own.

The exact model is called ``reference`` (:data:`EXACT`). Its former names ``exact`` and ``all four`` are refused
by :func:`get` with a one-line hint naming it (:data:`RENAMED`), so that an old command does not silently change
meaning. ("all four" remains the label of the ladder's rung "the paper's model with all four switches", which
equals the reference to round-off; that rung is the paper model, not a model of its own.)

Adding a model is one module and one :func:`register` call (docs/architecture.md, "Adding a model").
:func:`register` is public so that models from elsewhere (a plug-in) can be added the same way.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Protocol

import numpy as np

from ..core.errors import DeltarodError, shown
from ..core.params import Params
from ..core.terms import TorqueTerms
from ..core.trajectories import Trajectory
from . import mujoco_reference, paper_model, reference

#: The name of the exact model.
EXACT = "reference"
#: Names a model had before; :func:`get` refuses them with a hint naming the new one.
RENAMED = {"exact": EXACT, "all four": EXACT}


class TermsFunction(Protocol):
    def __call__(self, params: Params, traj: Trajectory, fix: frozenset[str], /) -> TorqueTerms: ...


class TorquesFunction(Protocol):
    def __call__(self, params: Params, traj: Trajectory, fix: frozenset[str], /) -> np.ndarray: ...


@dataclass(frozen=True)
class Model:
    """One dynamics model.

    ``name``: what a user types (``--model NAME``); ``description``: one line for help texts; ``kind``: what it is,
    as a report names it; ``terms``: ``(params, trajectory, fix) -> TorqueTerms`` (each term (N, 3) N·m);
    ``exact``: it is the specification's exact physics (it must meet the reference to round-off);
    ``switches``: the choices ``fix`` may switch to exact physics (empty: ``fix`` must be empty);
    ``engines``: what computes it (``numpy``, ``pinocchio``, ``mujoco``); ``needs``: the optional modules it imports
    (:mod:`deltarod.core.optional` names), which may be missing, and ``load``: the function that imports them (it
    returns the engine's module, or raises a DeltarodError saying how to install it); ``torques``: a faster path to
    the total torques (N, 3) N·m when the terms are not wanted (default: the terms' total); ``paper_switches``: for
    a model that is the paper's model with a set of switches on, that set (what the identification's regressor is
    built from), else None."""

    name: str
    description: str
    kind: str
    terms: TermsFunction
    exact: bool = False
    switches: tuple[str, ...] = ()
    engines: tuple[str, ...] = ("numpy",)
    needs: tuple[str, ...] = ()
    torques: TorquesFunction | None = field(default=None, compare=False)
    paper_switches: frozenset[str] | None = None
    load: Callable[[], ModuleType] | None = field(default=None, compare=False)

    def available(self) -> bool:
        """Whether the optional modules the model needs are installed."""
        try:
            self.require()
        except (DeltarodError, ImportError):
            return False
        return True

    def require(self) -> ModuleType | None:
        """The optional engine's module (None for a model that needs none); a :class:`DeltarodError` with the
        install hint when it is missing."""
        return self.load() if self.load is not None else None

    def fix(self, fix: Iterable[str] | str | None = None) -> frozenset[str]:
        """The switches ``fix`` (a set, or text such as ``rod-inertia,platform-mass`` or ``all``) checked against
        this model's: a model without switches takes none."""
        if not fix:
            return frozenset()
        if self.switches == paper_model.SWITCHES:  # the paper's switches: its parser and its messages
            return paper_model.parse_fix(fix) if isinstance(fix, str) else paper_model.as_fix(fix)
        words = [w.strip() for w in fix.split(",") if w.strip()] if isinstance(fix, str) else list(fix)
        if words in (["none"], []):
            return frozenset()
        if words == ["all"] and self.switches:
            return frozenset(self.switches)
        bad = [w for w in words if w not in self.switches]
        if bad:
            valid = f"valid switches: {', '.join(self.switches)}" if self.switches else "it has no switches"
            raise DeltarodError(f"the {self.name} model has no switch {', '.join(shown(w) for w in bad)}; {valid}")
        return frozenset(words)

    def compute(self, params: Params, traj: Trajectory, fix: Iterable[str] | str | None = None) -> TorqueTerms:
        """The torque terms along ``traj`` (see :class:`Model`)."""
        fixset = self.fix(fix)
        self.require()
        return self.terms(params, traj, fixset)

    def total(self, params: Params, traj: Trajectory, fix: Iterable[str] | str | None = None) -> np.ndarray:
        """The actuator torques (N, 3) N·m along ``traj``."""
        fixset = self.fix(fix)
        self.require()
        if self.torques is not None:
            return self.torques(params, traj, fixset)
        return self.terms(params, traj, fixset).total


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


def get(name: str) -> Model:
    """The model called ``name``; an unknown name, or a former one, is one line naming the choices."""
    if name in _MODELS:
        return _MODELS[name]
    if name in RENAMED:
        raise DeltarodError(f"the model {name!r} is now called {RENAMED[name]!r}")
    raise DeltarodError(f"unknown model {shown(name)}; expected one of {', '.join(_MODELS)}")


def models() -> tuple[Model, ...]:
    """Every registered model, in registration order."""
    return tuple(_MODELS.values())


def names() -> tuple[str, ...]:
    """The names of every registered model, in registration order."""
    return tuple(_MODELS)


def help_text() -> str:
    """``name: description`` of every model, for a command's help."""
    return "; ".join(f"{m.name}: {m.description}" for m in _MODELS.values())


# --------------------------------------------------------------------------------- the built-in models
def _reference_terms(params: Params, traj: Trajectory, fix: frozenset[str]) -> TorqueTerms:
    return reference.build(params).terms(traj)


def _reference_torques(params: Params, traj: Trajectory, fix: frozenset[str]) -> np.ndarray:
    return reference.build(params).torques(traj)


def _paper_terms(params: Params, traj: Trajectory, fix: frozenset[str]) -> TorqueTerms:
    return paper_model.terms(params, traj, fix)


def _traditional_terms(params: Params, traj: Trajectory, fix: frozenset[str]) -> TorqueTerms:
    return paper_model.terms(params, traj, rod=False)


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
        ),
        Model(
            "paper",
            "Zhang et al.'s model (its switches make some of its choices exact)",
            "paper's model",
            _paper_terms,
            switches=tuple(paper_model.SWITCHES),
            paper_switches=frozenset(),
        ),
        Model(
            "traditional",
            "the paper's Delta model without the telescopic rod (eq. 39)",
            "paper's model without the rod (eq. 39)",
            _traditional_terms,
            torques=_traditional_torques,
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
        ),
    )


for _m in _builtins():
    register(_m)
