"""QUADTEAM_FAULTS: parsed and checked, errors naming the setting; one seed gives the same fates."""

from __future__ import annotations

import pytest

from protocol.errors import FieldError
from protocol.faults import FaultInjector, FaultSpec


def test_settings_are_parsed() -> None:
    assert FaultSpec.parse("drop=0.1, delay=0.2,delay_s=0.03,seed=4") == FaultSpec(0.1, 0.2, 0.03, 4)
    assert FaultSpec.parse("") == FaultSpec()


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("drop=2", "QUADTEAM_FAULTS.drop: must be a fraction in [0, 1], got 2.0"),
        ("lose=0.1", "expected name=value with a name of"),
        ("delay=lots", "QUADTEAM_FAULTS.delay: not a number: 'lots'"),
        ("delay_s=60", "QUADTEAM_FAULTS.delay_s: must be in [0, 10] s"),
    ],
)
def test_bad_settings_are_refused_naming_them(text: str, problem: str) -> None:
    with pytest.raises(FieldError, match=problem.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        FaultSpec.parse(text)


def test_a_seed_repeats_its_fates_and_the_fractions_hold() -> None:
    spec = FaultSpec(drop=0.1, delay=0.2, seed=3)
    first, second = FaultInjector(spec), FaultInjector(spec)
    fates = [first.fate() for _ in range(5000)]
    assert fates == [second.fate() for _ in range(5000)]
    assert 0.08 < fates.count("dropped") / 5000 < 0.12
    assert 0.15 < fates.count("delayed") / 5000 / 0.9 < 0.25
    assert first.counters["injected_dropped"] == fates.count("dropped")
