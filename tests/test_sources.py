"""The project cites only what a clone contains: the paper, by its own numbers, or its own docs.

The engineering basis the model is built from is `docs/basis.md`; a citation of it reads
"docs/basis.md §N" and must name one of its headings. Nothing may cite a document outside the
repository (the former "spec" and its file).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BASIS = ROOT / "docs" / "basis.md"

# Files held to the rule, as globs relative to the repository root. Each glob must match a file.
CHECKED = [
    "README.md",
    "docs/**/*.md",
    "src/excavsim/data/**/*.toml",
    "src/**/*.py",
    "tests/**/*.py",
    "scripts/**/*.py",
    "examples/**/*.py",
    "benchmarks/**/*.py",
]
# Not covered yet: docs/architecture.md is being written on another branch and may not exist here
# yet (a path that does not exist matches nothing). Move each entry into CHECKED once its
# citations are fixed; the aim is an empty list.
NOT_YET_COVERED: list[str] = []  # every file is checked
# This file names the forbidden patterns in order to test them.
EXEMPT = ["tests/test_sources.py"]

# The folder and the file name of the external document, spelt in pieces so that this file does
# not contain them either.
FOLDER = "shared" + "/"
FILE = "physics" + "-" + "spec"
# A citation of the external document: its path, or "spec" used as the name of a document
# ("spec section 4", "spec §4", "spec 4.6", "spec Mode B", "the spec", "the spec's ...",
# "Spec §9's", "(spec: 0.60-0.71)", "(spec, paper)", "spec numbers", a last column "| spec |").
# Deliberately not matched: "spec" as a sweep axis ("a malformed spec", "the specs",
# "| Spec | Values |"), "spectral", "specified".
EXTERNAL_CITATION = re.compile(
    re.escape(FOLDER) + r"|physics[-_ ]?spec"
    r"|\bspec(?:ification)?\s*(?:'|’)s\b"
    r"|\bthe\s+(?:engineering\s+)?spec(?:ification)?\b"
    r"|\bspec(?:ification)?\s+(?:sections?\b|§|mode\b)"
    r"|\bspec(?:ification)?§"
    r"|\bspec:?\s*[−-]?\d"  # "(spec: 0.60-0.71)", "(spec −0.49 to −0.62)"
    r"|\(spec,\s*(?:the\s+)?paper\b"
    r"|#\s*spec:"  # a comment "# spec: ..."
    r"|\bspec\s+(?:numbers?|values?|gains?|formulas?)\b"
    r"|\|\s*spec\s*\|\s*$",  # a table's last column named after the document
    re.IGNORECASE | re.MULTILINE,
)
# A line break may fall inside a citation ("of spec" / "§4.6"); in a TOML or Python comment the
# next line starts with "#".
CONTINUATION = re.compile(r"^\s*#*\s*")

# "docs/basis.md §4.6", and the sections chained after it: "docs/basis.md §0, §1 and §4.6",
# "docs/basis.md §4–§9".
SECTION = r"§\s*\d+(?:\.\d+)*"
BASIS_CITATION = re.compile(
    rf"docs/basis\.md\s*((?:{SECTION})(?:\s*(?:,|and|or|to|–|-)\s*{SECTION})*)"
)
SECTION_NUMBER = re.compile(r"§\s*(\d+(?:\.\d+)*)")
# A numbered heading of basis.md: "## 4. Control architecture", "### 4.6 Time-delay ...".
HEADING = re.compile(r"^#{1,6}\s+(\d+(?:\.\d+)*)\.?\s", re.MULTILINE)


def _files(patterns: list[str]) -> set[Path]:
    return {p for pattern in patterns for p in ROOT.glob(pattern) if p.is_file()}


def checked_files() -> list[Path]:
    skip = _files(NOT_YET_COVERED) | _files(EXEMPT)
    return sorted(_files(CHECKED) - skip)


def external_citations(text: str) -> list[tuple[int, str]]:
    """(line number, line) of every line on which a citation of the external document starts.

    Each line is searched together with the next one, so that a citation broken across two lines
    is found too; a hit counts for the line it starts on.
    """
    lines = text.splitlines()
    found = []
    for index, line in enumerate(lines):
        following = lines[index + 1] if index + 1 < len(lines) else ""
        window = line + " " + CONTINUATION.sub("", following)
        if EXTERNAL_CITATION.search(line) or any(
            m.start() < len(line) for m in EXTERNAL_CITATION.finditer(window)
        ):
            found.append((index + 1, line.strip()))
    return found


def basis_sections(text: str) -> set[str]:
    """The section numbers that are headings of basis.md."""
    return set(HEADING.findall(text))


def cited_sections(text: str) -> list[str]:
    """Every section number cited as docs/basis.md §N in a text (chained lists included)."""
    return [
        number
        for match in BASIS_CITATION.finditer(text)
        for number in SECTION_NUMBER.findall(match.group(1))
    ]


def _relative(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


# --- the checks are real -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "planted",
    [
        'source = "[V] step tests (spec section 9)"',
        "the spec's t = 0 pose",
        "Spec §4 describes two ways",
        f"as read by {FOLDER}{FILE}.md sections 4-9",
        "quintic time law (spec 4.1)",
        "a rigid-body model (spec Mode B)",
        "Sections 2 and 3 of the spec were re-derived",
        "Like the Spec, this is per axis",
        "Spec §9's K_vel retracting",
        "the engineering specification",
        f"see `{FILE}.md` §1",
        "strokes are 0.603-0.713 m (spec: 0.60-0.71)",
        "| 1 (spec, paper) | 37 % |",
        "| zeta_h (spec formula, V_t = V1+V2) |",
        "- **Spec numbers**:",
        "| | boom | arm | bucket | spec |",
        "r2 is -0.485 to -0.620 m (spec −0.49 to −0.62)",
        "(dict(MODE_A, adaptation_gain=0.2), False),  # spec: Mode A cannot use eta = 0.2",
        "with a laggy servo (half the spec gains)",
    ],
)
def test_a_planted_external_citation_is_caught(planted):
    text = f"first line\n{planted}\nlast line\n"
    assert external_citations(text) == [(2, planted)]


@pytest.mark.parametrize(
    "fine",
    [
        'Give spec texts `["KEY=LO:HI:N"]`',
        "a malformed spec, an empty range",
        "This includes the specs, seed, samples",
        "| Spec | Values |",
        "a relative spec may address a whole vector.\nAn absolute spec on a vector is an error",
        "the spectral radius of the estimate",
        "module = importlib.util.module_from_spec(spec)",
        "def test_grid_specs(spec, values, relative):",
        "spec: str  # the text it was parsed from",
        "if kind == 'grid' and not isinstance(spec, str):",
        "the paper's scenario as specified",
        "docs/basis.md §4.6 and the paper's Eq. (22)",
    ],
)
def test_other_uses_of_the_word_pass(fine):
    assert external_citations(fine) == []


@pytest.mark.parametrize(
    "first, second",
    [
        ("It is used for the TDE feed-forward of spec", "  §4.6; when it is used, set K_ff = 0."),
        ("# the well-posed environment of spec", "# section 6: k_ey = 1000 + 500 sin(pi t / 6)"),
        ("    # as the", "    # spec says"),
    ],
)
def test_a_citation_broken_across_two_lines_is_caught(first, second):
    assert external_citations(f"{first}\n{second}\n") == [(1, first.strip())]


def test_a_planted_file_is_found_by_the_scan(tmp_path):
    planted = tmp_path / "planted.md"
    planted.write_text("# Title\n\nAs the spec says (spec §4), ...\n", encoding="utf-8")
    assert external_citations(planted.read_text("utf-8")) == [
        (3, "As the spec says (spec §4), ...")
    ]


def test_citations_are_read_with_their_chained_sections():
    text = (
        "see docs/basis.md §4.6; docs/basis.md §0, §1 and §4.6 and docs/basis.md §4–§9,\n"
        "or docs/basis.md §7.1). Not a citation: §3 alone, or claim 3 of §8.3."
    )
    assert cited_sections(text) == ["4.6", "0", "1", "4.6", "4", "9", "7.1"]


def test_an_unknown_section_is_reported():
    headings = basis_sections("## 4. Control architecture\n\n### 4.6 Time-delay feed-forward\n")
    assert headings == {"4", "4.6"}
    cited = cited_sections("the gains (docs/basis.md §4.6, §4.10)")
    assert [number for number in cited if number not in headings] == ["4.10"]


def test_the_scan_covers_the_data_files_the_docs_the_readme_and_the_code():
    files = {_relative(p) for p in checked_files()}
    assert "docs/basis.md" in files and "docs/model.md" in files
    assert "src/excavsim/data/machines/paper.toml" in files
    assert "src/excavsim/data/scenarios/paper-levelling.toml" in files
    assert len([f for f in files if f.startswith("docs/parts/")]) >= 6
    assert "README.md" in files
    assert {"src/excavsim/cli.py", "src/excavsim/model/hydraulics.py"} <= files
    assert "src/excavsim/paper/reproduce.py" in files
    for folder in ("tests", "scripts", "examples", "benchmarks"):
        assert any(f.startswith(folder + "/") and f.endswith(".py") for f in files), folder
    assert "tests/test_sources.py" not in files  # it plants the forbidden patterns


@pytest.mark.parametrize("pattern", CHECKED)
def test_every_checked_glob_matches_a_file(pattern):
    # A glob that matches nothing (a typo, a moved folder) would check nothing and pass.
    assert _files([pattern]), f"{pattern} matches no file"


def test_a_file_not_yet_covered_is_skipped_when_present_and_harmless_when_absent(
    tmp_path, monkeypatch
):
    # a file listed as not yet covered: absent, its entry removes nothing and fails nothing
    monkeypatch.setitem(globals(), "NOT_YET_COVERED", ["docs/architecture.md"])
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "model.md").write_text("x", encoding="utf-8")
    (tmp_path / "README.md").write_text("x", encoding="utf-8")
    monkeypatch.setitem(globals(), "ROOT", tmp_path)
    expected = ["README.md", "docs/model.md"]
    assert [_relative(p) for p in checked_files()] == expected
    (tmp_path / "docs" / "architecture.md").write_text("the spec says", encoding="utf-8")
    assert [_relative(p) for p in checked_files()] == expected


# --- the rule ----------------------------------------------------------------------------------


def test_no_checked_file_cites_a_document_outside_the_repository():
    found = [
        f"{_relative(path)}:{number}: {line}"
        for path in checked_files()
        for number, line in external_citations(path.read_text("utf-8"))
    ]
    assert not found, "cite the paper or docs/basis.md §N instead:\n" + "\n".join(found)


def test_the_basis_keeps_its_numbered_sections():
    headings = basis_sections(BASIS.read_text("utf-8"))
    assert {str(n) for n in range(10)} <= headings
    assert {"1.3", "1.7", "4.1", "4.6", "4.8", "4.9", "6.3", "7.2", "8.3", "9.7"} <= headings


def test_every_basis_citation_names_a_heading():
    headings = basis_sections(BASIS.read_text("utf-8"))
    unknown = [
        f"{_relative(path)}: docs/basis.md §{number}"
        for path in checked_files()
        for number in cited_sections(path.read_text("utf-8"))
        if number not in headings
    ]
    assert not unknown, "no such heading in docs/basis.md:\n" + "\n".join(unknown)


def test_the_basis_refers_only_to_its_own_sections():
    text = BASIS.read_text("utf-8")
    headings = basis_sections(text)
    unknown = sorted(set(SECTION_NUMBER.findall(text)) - headings)
    assert not unknown, f"docs/basis.md refers to missing sections: {unknown}"
