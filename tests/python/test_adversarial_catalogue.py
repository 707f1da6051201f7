"""tools/adversarial_catalogue.py, short: a sample of the catalogue of mutated inputs (every input
kind: scenarios, presets, experiments, `--set`, command lines, action files, run folders,
demonstration sets) never makes readerlab panic, abort or hang, and never loses data. The whole
catalogue (1258 cases, a few minutes) is docs/notes/adversarial-catalogue.md."""

import importlib.util
import sys

import pytest
from conftest import ROOT

SAMPLE = 60


def _catalogue_module():
    spec = importlib.util.spec_from_file_location("adversarial_catalogue", ROOT / "tools" / "adversarial_catalogue.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_the_catalogue_is_the_same_for_the_same_seed(readerlab_bin, tmp_path):
    cat = _catalogue_module()
    fx = cat.build_fixtures(readerlab_bin, tmp_path)
    first = [(c.id, c.mutation, c.argv) for c in cat.catalogue(41, fx)]
    again = [(c.id, c.mutation, c.argv) for c in cat.catalogue(41, fx)]
    other = [(c.id, c.mutation, c.argv) for c in cat.catalogue(42, fx)]
    assert first == again
    assert first != other
    assert len(first) >= 500
    assert {c.kind for c in cat.catalogue(41, fx)} == set(cat.KINDS)


@pytest.fixture(scope="module")
def sample_results(readerlab_bin, tmp_path_factory):
    cat = _catalogue_module()
    work = tmp_path_factory.mktemp("catalogue")
    fx = cat.build_fixtures(readerlab_bin, work)
    cases = cat.sample(cat.catalogue(41, fx), SAMPLE)
    assert {c.kind for c in cases} == set(cat.KINDS)
    return cat.run_cases(cases, fx, readerlab_bin, work, jobs=2, timeout=60)


def _lines(results):
    return "\n".join(
        f"{r.case.id} {r.cls} exit {r.rc}, {r.stderr_lines} stderr lines: {r.case.mutation}: readerlab {' '.join(r.case.argv)}: {r.error_line}"
        + (f" (data lost: {'; '.join(r.data_lost)})" if r.data_lost else "")
        for r in results
    )


def test_no_mutated_input_makes_readerlab_panic_abort_hang_or_lose_data(sample_results):
    bad = [r for r in sample_results if r.cls in ("BUG", "ABORT", "TIMEOUT") or r.data_lost]
    if bad:
        pytest.fail(_lines(bad), pytrace=False)


def test_every_refusal_is_one_error_line_with_the_contract_exit_code(sample_results):
    # Exit 2 for bad input, 1 only where the case's output cannot be written.
    malformed = [r for r in sample_results if r.cls == "OTHER" or r.contract]
    if malformed:
        pytest.fail(_lines(malformed), pytrace=False)
