"""The analysis layer: what the models are used for, nothing written as a report yet.

Comparisons and the ladder of switches, studies over many cases, identification and its excitation, measured joint
logs and the validation against them, closed-loop control, and the provenance of a run. An analysis module imports
:mod:`deltarod.core`, :mod:`deltarod.robots` and :mod:`deltarod.models`. See docs/architecture.md.
"""
