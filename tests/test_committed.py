"""tests/committed.py: a committed generated file is current when only its numbers' round-off differs."""

from __future__ import annotations

from committed import same_to_round_off

OLD = '<origin xyz="0.2 0.0 0.0" rpy="0.0 1.5499614861262483 0.0"/>\n<mass value="0.25"/>\n'


def test_round_off_is_current():
    assert same_to_round_off(OLD, OLD.replace("1.5499614861262483", "1.5499614861262487")) is None


def test_a_changed_number_is_stale():
    assert same_to_round_off(OLD, OLD.replace("0.25", "0.2500000001")) == "number 7: 0.25 is now 0.2500000001"


def test_a_changed_word_or_a_missing_line_is_stale():
    assert same_to_round_off(OLD, OLD.replace("mass", "masses")).startswith("line 2:")
    assert same_to_round_off(OLD, OLD.splitlines()[0] + "\n") == "the files have different lengths"
