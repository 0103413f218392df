"""The parameters the models are linear in (names, units, the two steps) and the models identified (the paper's
model with its switches, or the exact model, ``reference``)."""

from __future__ import annotations

from collections.abc import Iterable

from ...core.errors import DeltarodError
from ...core.params import DESCRIPTIONS as _PARAM_DESCRIPTIONS
from ...core.params import UNITS as _PARAM_UNITS
from ...core.params import Params
from ...models import paper_model, registry

#: Every parameter the models are linear in, in table order.
PARAMETERS = ("I_u", "m_a", "m_b", "m_p", "f_v", "f_c", "m_l1", "m_l2", "c_d")
#: Step 1 (the Delta without its rod, eqs. 41-43).
DELTA = ("I_u", "m_a", "m_b", "m_p", "f_v", "f_c")
#: Step 2 (the telescopic rod, eqs. 44-45).
ROD = ("m_l1", "m_l2", "c_d")
UNITS = {"I_u": "kg·m²", **{k: _PARAM_UNITS[k] for k in PARAMETERS if k != "I_u"}}
DESCRIPTIONS = {
    "I_u": "upper-arm inertia about the motor axis, I_m + m_a a²/3 + m_b a² (eq. 36)",
    **{k: _PARAM_DESCRIPTIONS[k] for k in PARAMETERS if k != "I_u"},
}
#: Parameters that a valid :class:`~deltarod.core.params.Params` needs strictly positive (the others non-negative).
POSITIVE = ("m_a", "m_b")

#: The models that can be identified, from :mod:`deltarod.models.registry`: those that are the paper's model with
#: a set of switches on (its regressor is linear in the parameters), name -> those switches.
MODELS = {m.name: m.paper_switches for m in registry.models() if m.paper_switches is not None}


def model_fix(model: str = "paper", fix: Iterable[str] | str | None = None) -> frozenset[str]:
    """The switches of a model: ``paper`` (none, or ``fix``) or ``reference`` (all four; ``fix`` must be empty)."""
    if model not in MODELS:
        if model in registry.RENAMED:
            registry.get(model)  # the hint naming the new name
        raise DeltarodError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")
    extra = paper_model.parse_fix(fix) if isinstance(fix, str) else frozenset(fix or ())
    switches = MODELS[model]
    if switches:
        if extra and extra != switches:
            raise DeltarodError(f"the {model} model has all four switches on already: switches apply to the paper model only")
        return switches
    return frozenset(paper_model.as_fix(extra))


def model_label(fix: frozenset[str]) -> str:
    """``paper``, ``reference`` (all four switches) or ``paper+rod-inertia+...``."""
    fix = frozenset(fix)
    if not fix:
        return "paper"
    if fix == MODELS[registry.EXACT]:
        return registry.EXACT
    return "paper+" + "+".join(s for s in paper_model.SWITCHES if s in fix)


def parameter_names(fix: Iterable[str] | str = frozenset(), delta: bool = True, rod: bool = True) -> tuple[str, ...]:
    """The parameters of the model with switches ``fix``: ``m_p`` only with ``platform-mass``."""
    fix = paper_model.as_fix(fix)
    keep = (DELTA if delta else ()) + (ROD if rod else ())
    return tuple(k for k in keep if k != "m_p" or "platform-mass" in fix)


def parameter_values(params: Params) -> dict[str, float]:
    """The identification parameters of a parameter set (``I_u`` by eq. 36)."""
    return {"I_u": params.I_u, **{k: float(getattr(params, k)) for k in PARAMETERS if k != "I_u"}}
