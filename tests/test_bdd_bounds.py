"""Bounded work on hostile sizes in BDD models (issue 21, item 3): a combination/permutation set and a
variation's scenarios are counted before they are enumerated and refused above ``--max-scenarios``."""

from __future__ import annotations

import itertools
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from exsce.bdd.cli import main
from exsce.bdd.model import selection_count

KITCHEN = Path(__file__).resolve().parents[1] / "examples" / "kitchen"
HOLD_SET = "var <tmpl-hold.cfg>: { <configs.cfg-home>, <configs.cfg-ready> }"


def _kitchen(tmp: Path, hold_set: str) -> Path:
    """The kitchen story with the hold scenario's configuration set replaced by ``hold_set``."""
    shutil.copy(KITCHEN / "kitchen.scene", tmp / "kitchen.scene")
    text = (KITCHEN / "kitchen.bdd").read_text()
    assert HOLD_SET in text
    path = tmp / "story.bdd"
    path.write_text(text.replace(HOLD_SET, f"var <tmpl-hold.cfg>: {hold_set}"))
    return path


@pytest.mark.parametrize("ordered", [False, True])
@pytest.mark.parametrize("repeat", [False, True])
def test_selection_count_is_what_itertools_yields(ordered: bool, repeat: bool) -> None:
    for k, n in itertools.product(range(6), range(1, 6)):
        base = range(k)
        if ordered:
            gen = itertools.product(base, repeat=n) if repeat else itertools.permutations(base, n)
        else:
            gen = itertools.combinations_with_replacement(base, n) if repeat else itertools.combinations(base, n)
        assert selection_count(k, n, ordered, repeat) == sum(1 for _ in gen), (k, n)
    assert selection_count(10, 40, True, True) == 10**40
    assert selection_count(2, 1001, True, True) is None  # 2**1001: not computed


def test_selection_and_variation_at_the_limit_pass_and_one_above_is_refused(tmp_path: Path, capsys) -> None:
    """Hold: 2 permutations of 3 configurations = 6 sets; reach: 1 x 2 x 3 x 1 = 6 scenarios."""
    story = _kitchen(
        tmp_path, "select 2 permutations from { <configs.cfg-home>, <configs.cfg-ready>, <configs.cfg-left> }"
    )
    assert main(["validate", str(story), "--max-scenarios", "6"]) == 0
    assert "k:us-kitchen: ok: 3 variants, 15 scenarios" in capsys.readouterr().out
    assert main(["validate", str(story), "--max-scenarios", "5"]) == 2
    err = capsys.readouterr().err
    limit = "more than the limit of 5 (raise it with --max-scenarios)"
    assert f"{story}: k:hold/variation/set2: select 2 permutations from 3 values gives 6 sets, {limit}" in err, err
    assert f"{story}: k:reach/variation: the variation gives 6 scenarios, {limit}" in err, err
    assert main(["gherkin", str(story), "--max-scenarios", "5", "-o", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()


def test_forty_permutations_of_ten_values_are_refused_fast_in_little_memory(tmp_path: Path) -> None:
    """The reproducer (10**40 permutations with repetition reached 6 GB): exit 2 under a 1 GB address-space cap."""
    story = _kitchen(tmp_path, "select 40 permutations with repetition from { 1, 2, 3, 4, 5, 6, 7, 8, 9, 10 }")
    code = (
        "import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30));"
        "from exsce.bdd.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    r = subprocess.run([sys.executable, "-c", code, "validate", str(story)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "select 40 permutations with repetition from 10 values gives 1e+40 sets, more than the limit of 10000" in (
        r.stderr
    )
    assert resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before < 20
