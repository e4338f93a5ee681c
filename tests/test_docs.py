"""The repository's references stay inside the repository (issue 14).

The code, tests and docs cite the items of docs/errata.md as "errata D17", "errata A7-A12",
"errata D1-D3, D20" or in test names (``test_..._errata_a4``, ``test_..._erratum_d8``). Each
cited item must be defined on that page, as a heading "### D17. ...". No file may point at a
path outside the repository (the paper texts and the errata list the project started from lived
outside it). Bare IDs ("D9" after a page's note that its IDs are errata items) cannot be told
from matrix names such as A4 or B4, so only labelled citations are checked.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ERRATA_PAGE = ROOT / "docs" / "errata.md"
SCANNED_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".txt"}

_ID = r"[A-D][0-9]{1,2}"
#: "errata D17", "errata A7-A12", "errata A1, A2, A5", "errata D2/D3", "erratum C8 and C9".
_CITATION = re.compile(
    rf"\berrat(?:a|um)\s+({_ID}(?:(?:\s*[,/\-\u2013]\s*|\s+and\s+){_ID})*)\b", re.IGNORECASE)
#: Test names: test_rolling_constraint_sign_is_errata_a4, test_pi_gains_erratum_d9.
_TEST_NAME = re.compile(r"errat(?:a|um)_([a-d][0-9]{1,2})(?![0-9])")
_RANGE = re.compile(rf"({_ID})\s*[\-\u2013]\s*({_ID})", re.IGNORECASE)
_HEADING = re.compile(rf"^### ({_ID})\. ", re.MULTILINE)
#: Paths that lead out of the repository.
_OUTSIDE = ("../shared", "shared/papers", "ERRATA.md", "/work/")


def scanned_files() -> list[Path]:
    """Every text file of src/, tests/ and docs/, and README.md; not this file, whose own texts
    are made up to test the scanner."""
    this_file = Path(__file__).resolve()
    files = [ROOT / "README.md"]
    for top in ("src", "tests", "docs"):
        files += [p for p in (ROOT / top).rglob("*")
                  if p.suffix in SCANNED_SUFFIXES and "__pycache__" not in p.parts
                  and p.resolve() != this_file]
    return sorted(files)


def cited_ids(text: str) -> set[str]:
    """The errata items a text cites, ranges expanded ("A7-A12" cites A7, A8, ..., A12)."""
    ids: set[str] = set()
    for match in _CITATION.finditer(text):
        group = match.group(1)
        for lo, hi in _RANGE.findall(group):
            lo, hi = lo.upper(), hi.upper()
            if lo[0] != hi[0] or int(lo[1:]) > int(hi[1:]):
                ids.add(f"{lo}-{hi}")  # not a range of one section: reported as undefined
                continue
            ids.update(f"{lo[0]}{n}" for n in range(int(lo[1:]), int(hi[1:]) + 1))
        ids.update(i.upper() for i in re.findall(_ID, group, re.IGNORECASE))
    ids.update(i.upper() for i in _TEST_NAME.findall(text))
    return ids


def defined_ids() -> list[str]:
    return _HEADING.findall(ERRATA_PAGE.read_text(encoding="utf-8"))


def test_citation_scanner_reads_labels_ranges_lists_and_test_names():
    # The scanner itself, on text written for it: what it must find and what it must not.
    text = ("per errata D1-D3, D20; errata A7, A8, A10-A12 and errata C5 and C6 (errata B2/B3);\n"
            "def test_x_is_errata_a4(): ...  def test_y_erratum_d9(): ...\n"
            "errata D10's factor; errata items; the errata lists; errata A: A1 bare; A4 - B4 k\n")
    assert cited_ids(text) == {"D1", "D2", "D3", "D20", "A7", "A8", "A10", "A11", "A12",
                               "C5", "C6", "B2", "B3", "A4", "D9", "D10"}
    assert cited_ids("errata D17") == {"D17"} and cited_ids("errata D99") == {"D99"}
    assert "A9-B2" in cited_ids("errata A9-B2")


def test_errata_page_defines_each_item_once_and_in_order():
    # Each section's items are numbered 1, 2, 3, ... without gaps or repeats, so that a merge
    # that drops or doubles an item shows here.
    ids = defined_ids()
    assert len(ids) == len(set(ids))
    for section in "ABCD":
        numbers = [int(i[1:]) for i in ids if i[0] == section]
        assert numbers == list(range(1, len(numbers) + 1)), section
        assert numbers, section


def test_every_cited_errata_item_is_defined():
    defined = set(defined_ids())
    undefined = {}
    for path in scanned_files():
        missing = cited_ids(path.read_text(encoding="utf-8")) - defined
        if missing:
            undefined[str(path.relative_to(ROOT))] = sorted(missing)
    assert not undefined, f"errata items cited but not defined in docs/errata.md: {undefined}"


@pytest.mark.parametrize("needle", _OUTSIDE)
def test_no_reference_leaves_the_repository(needle):
    hits = []
    for path in scanned_files():
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if needle in line:
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not hits, "\n".join(hits)
