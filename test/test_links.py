"""Every reference to a file of the repository resolves, and none points outside it.

Checked, in docs/*.md, README.md and CHANGELOG.md, and in the comments, docstrings and
parameter descriptions (the string arguments of ``param(...)``) of every Python module of
the package and of the tests:

* markdown links ``[text](target)`` and images: the target, relative to the file as on
  GitHub, is a file or folder of the repository; a ``#anchor`` is a heading of the target
  (or of the same file) by GitHub's slug rules;
* file paths written in the text, backticked or plain (``docs/plant.md``,
  ``config/robot.yaml``, ``test/test_faults.py``, ``docs/equations.md#errata``): the path
  exists from the repository root or, in a markdown file, from its folder, or it is the
  tail of exactly one file's path (``analysis/metrics.py``); a bare file name
  (``test_faults.py``) is some file's name; a section named in quotes after a markdown
  file (``docs/plant.md "Traction lag"``) occurs in that file;
* nothing points outside the repository: no link to an absolute or escaping path, no
  ``../`` path that leaves it, nothing under ``/work/`` (where the unversioned files next
  to the checkouts live).

Web addresses are not checked (there is no network). Not references, and so skipped: the
files a run or a sweep writes (:data:`OUTPUT_NAMES`), ``.mcap`` storage files, names with
placeholders (``<run>_0.mcap``, ``config/*.yaml``) and paths into a colcon workspace's
``install/``, ``build/`` or ``log/``.
"""

from __future__ import annotations

import ast
import io
import posixpath
import re
import subprocess
import tokenize
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: This file: its docstring names what it checks, which need not exist.
SELF = Path(__file__).resolve().relative_to(REPO).as_posix()
PACKAGES = ("omni_humanoid_core", "omni_humanoid_ros", "omni_humanoid_control",
            "omni_humanoid_sim", "omni_humanoid_tools")

#: Files the harness, the analysis and the sweep write into a run or sweep folder.
OUTPUT_NAMES = frozenset({"metrics.json", "metadata.yaml", "params.yaml", "summary.json",
                          "summary.md", "sweep.yaml"})
#: Folders of a colcon workspace, outside any checkout.
WORKSPACE_TREES = frozenset({"install", "build", "log"})

_EXTENSIONS = "py|md|yaml|yml|json|png|urdf|txt|cfg|toml|xml|lock|cff|csv"
#: A file path in running text, with an optional ``#anchor``.
PATH_RE = re.compile(
    r"(?<![\w./<>*{}$~-])((?:\.\.?/)*(?:[\w.-]+/)*[\w-]+(?:\.[\w-]+)*\.(?:" + _EXTENSIONS
    + r"))(#[\w-]+)?(?![\w/*<>{}])")
#: A markdown link or image: ``[text](target)`` or ``[text](target "title")``.
LINK_RE = re.compile(r"!?\[((?:[^\[\]]|\[[^\]]*\])*)\]\(\s*<?([^)\s>]*)>?(?:\s+\"[^\"]*\")?\s*\)")
URL_RE = re.compile(r"\b[a-z][a-z0-9+.-]*://\S+|\bmailto:\S+")
ESCAPE_RE = re.compile(r"(?<![\w.])(?:\.\./)+[\w.-][\w./-]*")
MACHINE_RE = re.compile(r"(?<![\w.~-])/work/[\w./-]*")
CODE_SPAN_RE = re.compile(r"(`+)(.+?)\1")
#: A section named in quotes right after a markdown file: ``docs/plant.md, "Commands"``.
SECTION_RE = re.compile(r',? \(?"([^"]+)"')
HEADING_RE = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)(?:\s+#+)?\s*$")
FENCE_RE = re.compile(r"^ {0,3}(`{3,}|~{3,})")


@dataclass(frozen=True)
class Text:
    """A piece of text to check: where it is, whether it is markdown, and whether it is in
    a fenced code block there (where ``[text](target)`` is no link)."""

    path: str
    line: int
    text: str
    markdown: bool = False
    code: bool = False


def repo_files(root: Path = REPO) -> frozenset[str]:
    """Every file of the checkout (tracked, or new and not ignored), POSIX and relative."""
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                         cwd=root, capture_output=True, text=True, check=True).stdout
    return frozenset(line for line in out.splitlines() if (root / line).is_file())


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text: markup dropped, lower case, every character
    but letters, digits, '-' and '_' dropped, spaces to '-'."""
    text = LINK_RE.sub(lambda m: m.group(1), heading)
    text = re.sub(r"<[^>]+>", "", text).replace("`", "").replace("*", "")
    return "".join(c for c in text.lower() if c.isalnum() or c in "-_ ").replace(" ", "-")


def markdown_lines(text: str) -> Iterator[tuple[int, str, bool]]:
    """(line number, line, inside a fenced code block) for every line but the fences."""
    fence = ""
    for number, line in enumerate(text.splitlines(), start=1):
        match = FENCE_RE.match(line)
        if match and (not fence or (match.group(1)[0] == fence[0]
                      and len(match.group(1)) >= len(fence))):
            fence = "" if fence else match.group(1)
            continue
        yield number, line, bool(fence)


def anchors(text: str) -> frozenset[str]:
    """The anchors of a markdown text's headings, duplicates numbered as GitHub does."""
    seen: dict[str, int] = {}
    out = set()
    for _number, line, in_code in markdown_lines(text):
        match = None if in_code else HEADING_RE.match(line)
        if match:
            base = slug(match.group(2))
            count = seen.get(base, 0)
            seen[base] = count + 1
            out.add(base if count == 0 else f"{base}-{count}")
    return frozenset(out)


def markdown_texts(path: str, text: str) -> Iterator[Text]:
    """One :class:`Text` per line of a markdown file (fenced code included)."""
    for number, line, in_code in markdown_lines(text):
        yield Text(path, number, line, markdown=True, code=in_code)


def _call_name(node: ast.Call) -> str:
    func = node.func
    return func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")


def python_texts(path: str, source: str) -> Iterator[Text]:
    """The comments, docstrings and ``param(...)`` descriptions of a Python module."""
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            yield Text(path, token.start[0], token.string)
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            first = node.body[0] if node.body else None
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                for offset, line in enumerate(first.value.value.splitlines()):
                    yield Text(path, first.lineno + offset, line)
        elif isinstance(node, ast.Call) and _call_name(node) == "param":
            for arg in ast.walk(node):
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                    yield Text(path, arg.lineno, arg.value)


class Resolver:
    """Resolves references against a set of repository files."""

    def __init__(self, files: Iterable[str], read: dict[str, str] | None = None) -> None:
        self.files = frozenset(files)
        self.folders = frozenset(posixpath.dirname(f) for f in self.files) - {""}
        self.folders |= {posixpath.join(*f.split("/")[:i]) for f in self.folders
                         for i in range(1, f.count("/") + 1)}
        self.names = frozenset(posixpath.basename(f) for f in self.files)
        self._read = read
        self._anchors: dict[str, frozenset[str]] = {}

    def anchors_of(self, path: str) -> frozenset[str]:
        """The heading anchors of the markdown file ``path``."""
        if path not in self._anchors:
            self._anchors[path] = anchors(self.text_of(path))
        return self._anchors[path]

    def exists(self, path: str) -> bool:
        return path in self.files or path in self.folders

    def find(self, written: str, base: str) -> str | None:
        """The file a written path means, from the root, from ``base`` or as a tail."""
        candidates = [posixpath.normpath(written)]
        if base:
            candidates.append(posixpath.normpath(posixpath.join(base, written)))
        for candidate in candidates:
            if self.exists(candidate):
                return candidate
        if "/" not in written:
            return written if written in self.names else None
        tails = [f for f in self.files if f.endswith("/" + written)]
        return tails[0] if len(tails) == 1 else None

    def text_of(self, path: str) -> str:
        """The text of the repository file ``path``."""
        return (self._read[path] if self._read is not None
                else (REPO / path).read_text(encoding="utf-8"))

    def check_section(self, target: str, section: str) -> str | None:
        """None if the quoted ``section`` occurs in the markdown file ``target``."""
        if section.lower() not in self.text_of(target).lower():
            return f"{target} has no section {section!r}"
        return None

    def check_anchor(self, target: str, anchor: str) -> str | None:
        """None if ``#anchor`` is a heading of the markdown file ``target``."""
        if not target.endswith(".md"):
            return f"#{anchor} on {target}, which is not a markdown file"
        if anchor not in self.anchors_of(target):
            return f"{target} has no heading #{anchor}"
        return None


def _outside(path: str, base: str) -> bool:
    return posixpath.normpath(posixpath.join(base, path)).startswith("../")


def check_link(target: str, text: Text, resolver: Resolver) -> str | None:
    """The problem with one markdown link target, or None."""
    if URL_RE.fullmatch(target):
        return None
    if target.startswith("#"):
        return resolver.check_anchor(text.path, target[1:])
    if target.startswith("/") or ":" in target.split("/")[0]:
        return f"link to {target!r} points outside the repository"
    base = posixpath.dirname(text.path)
    file_part, _, anchor = target.partition("#")
    if _outside(file_part, base):
        return f"link to {target!r} points outside the repository"
    resolved = posixpath.normpath(posixpath.join(base, file_part))
    if not resolver.exists(resolved):
        return f"link to {target!r}: no {resolved} in the repository"
    return resolver.check_anchor(resolved, anchor) if anchor else None


def check_path(written: str, anchor: str, text: Text, resolver: Resolver,
               section: str | None = None) -> str | None:
    """The problem with one file path written in the text (followed by ``#anchor`` or a
    quoted ``section``), or None."""
    if posixpath.basename(written) in OUTPUT_NAMES or written.split("/")[0] in WORKSPACE_TREES:
        return None
    base = posixpath.dirname(text.path) if text.markdown else ""
    resolved = resolver.find(written, base)
    if resolved is None:
        return f"{written!r} is no file of the repository"
    if anchor:
        return resolver.check_anchor(resolved, anchor)
    if section is not None and resolved.endswith(".md"):
        return resolver.check_section(resolved, section)
    return None


def problems(texts: Iterable[Text], resolver: Resolver) -> list[str]:
    """Every broken reference in ``texts``, as ``path:line: what``."""
    found = []
    for text in texts:
        line = text.text
        if text.markdown:
            without_code = CODE_SPAN_RE.sub(lambda m: " " * len(m.group(0)), line)
            for match in () if text.code else LINK_RE.finditer(without_code):
                problem = check_link(match.group(2), text, resolver)
                if problem:
                    found.append(f"{text.path}:{text.line}: {problem}")
            # A link is checked by its target (and one in a code span is an example of the
            # syntax): neither its text nor its target is a path in the text.
            line = LINK_RE.sub(" ", line)
        line = URL_RE.sub(" ", line)
        base = posixpath.dirname(text.path) if text.markdown else ""
        for match in ESCAPE_RE.finditer(line):
            if _outside(match.group(0), base):
                found.append(f"{text.path}:{text.line}: {match.group(0)!r} points outside "
                             "the repository")
        for match in MACHINE_RE.finditer(line):
            found.append(f"{text.path}:{text.line}: {match.group(0)!r} points outside the "
                         "repository")
        for match in PATH_RE.finditer(line):
            if _outside(match.group(1), base):
                continue  # ESCAPE_RE has reported it
            quoted = SECTION_RE.match(line, match.end())
            problem = check_path(match.group(1), (match.group(2) or "#")[1:], text, resolver,
                                 quoted.group(1) if quoted else None)
            if problem:
                found.append(f"{text.path}:{text.line}: {problem}")
    return found


def documents(files: Iterable[str]) -> list[str]:
    """The markdown files checked: docs/*.md, README.md and CHANGELOG.md."""
    return sorted(f for f in files
                  if f in ("README.md", "CHANGELOG.md")
                  or (f.startswith("docs/") and f.endswith(".md") and f.count("/") == 1))


def python_modules(files: Iterable[str]) -> list[str]:
    """The Python files checked: the package's modules and the tests."""
    return sorted(f for f in files if f.endswith(".py") and f != SELF
                  and f.split("/")[0] in (*PACKAGES, "test"))


FILES = repo_files()
RESOLVER = Resolver(FILES)


def _texts(path: str) -> Iterator[Text]:
    source = (REPO / path).read_text(encoding="utf-8")
    return markdown_texts(path, source) if path.endswith(".md") else python_texts(path, source)


@pytest.mark.parametrize("path", [d for d in documents(FILES) if d != "README.md"])
def test_every_reference_in_the_docs_resolves(path: str) -> None:
    assert problems(_texts(path), RESOLVER) == []


def test_every_reference_in_the_readme_resolves() -> None:
    assert problems(_texts("README.md"), RESOLVER) == []


def test_every_reference_in_the_python_files_resolves() -> None:
    found = [p for path in python_modules(FILES) for p in problems(_texts(path), RESOLVER)]
    assert found == []


def test_the_checked_files_are_found() -> None:
    assert {"docs/design.md", "docs/equations.md", "docs/architecture.md"} <= set(
        documents(FILES))
    assert {"omni_humanoid_core/kinematics.py", "test/test_architecture.py"} <= set(
        python_modules(FILES))
    assert SELF == "test/test_links.py"
    assert SELF not in python_modules(FILES)


# The checker itself, on a small made-up repository.

_FAKE = {
    "docs/guide.md": "# Guide\n",
    "README.md": "# Top\n\n## Usage (quick)\n\n## Usage (quick)\n",
    "docs/plant.md": "# The plant\n\n```sh\n# not a heading\n```\n\n## Odometry calibration\n",
    "docs/figures/path.png": "",
    "config/robot.yaml": "",
    "omni_humanoid_tools/analysis/metrics.py": "",
    "omni_humanoid_core/bag/goals.py": "",
    "omni_humanoid_sim/bag/goals.py": "",
}
_FAKE_RESOLVER = Resolver(_FAKE, read=_FAKE)


def _md(line: str, path: str = "docs/guide.md") -> list[str]:
    return problems([Text(path, 7, line, markdown=True)], _FAKE_RESOLVER)


def test_checker_accepts_good_references() -> None:
    good = ("See [the plant](plant.md), [its calibration](plant.md#odometry-calibration), "
            "![path](figures/path.png), [top](../README.md#usage-quick-1), "
            "`config/robot.yaml`, docs/plant.md#the-plant, analysis/metrics.py, "
            'docs/plant.md "odometry calibration", `docs/plant.md`, "a quote" elsewhere, '
            'config/robot.yaml "not a markdown file", '
            "robot.yaml, [ROS](https://docs.ros.org/en/jazzy/x.md), bags/<run>/metrics.json, "
            "install/omni_humanoid/share/omni_humanoid/config/cascade.yaml, "
            "`[not a link](nowhere.md)` and a folder [config](../config).")
    assert _md(good) == []


@pytest.mark.parametrize(("line", "problem"), [
    ("[gone](plants.md)", "docs/guide.md:7: link to 'plants.md': no docs/plants.md in the "
                          "repository"),
    ("[x](plant.md#traction-lag)", "docs/guide.md:7: docs/plant.md has no heading "
                                   "#traction-lag"),
    ("[x](plant.md#not-a-heading)", "docs/guide.md:7: docs/plant.md has no heading "
                                    "#not-a-heading"),
    ("[x](#usage)", "docs/guide.md:7: docs/guide.md has no heading #usage"),
    ("[x](../../shared/DESIGN.md)", "docs/guide.md:7: link to '../../shared/DESIGN.md' "
                                    "points outside the repository"),
    ("[x](/work/shared/DESIGN.md)", "docs/guide.md:7: link to '/work/shared/DESIGN.md' "
                                    "points outside the repository"),
    ("the paper (`/work/shared/seed`)", "docs/guide.md:7: '/work/shared/seed' points "
                                        "outside the repository"),
    ("see ../../shared/PAPER_NOTES.md", "docs/guide.md:7: '../../shared/PAPER_NOTES.md' "
                                        "points outside the repository"),
    ("`core/goals.py`", "docs/guide.md:7: 'core/goals.py' is no file of the repository"),
    ("goals.py is fine but `x/goals.py` is not",
     "docs/guide.md:7: 'x/goals.py' is no file of the repository"),
    ("DESIGN.md", "docs/guide.md:7: 'DESIGN.md' is no file of the repository"),
    ("config/robot.yaml#top", "docs/guide.md:7: #top on config/robot.yaml, which is not a "
                              "markdown file"),
    ('see docs/plant.md, "Traction lag"', "docs/guide.md:7: docs/plant.md has no section "
                                          "'Traction lag'"),
])
def test_checker_reports_bad_references(line: str, problem: str) -> None:
    assert _md(line) == [problem]


def test_checker_reads_fenced_code_for_paths_but_not_links() -> None:
    text = "# Guide\n\n```sh\n# [x](gone.md) is shell\ncat config/robots.yaml\n```\n"
    assert problems(markdown_texts("docs/guide.md", text), _FAKE_RESOLVER) == [
        "docs/guide.md:5: 'config/robots.yaml' is no file of the repository"]


def test_checker_reads_python_comments_docstrings_and_descriptions() -> None:
    source = ('"""Module: see docs/plant.md#odometry-calibration and DESIGN.md."""\n'
              "x = 1  # PAPER_NOTES.md 3, `docs/gone.md`\n"
              "def f():\n"
              '    """../shared/STYLE.md"""\n'
              'y = param(0.0, "Gain (docs/plant.md#gain).", 0.0, 1.0)\n'
              'z = "not checked: nowhere.md"\n')
    texts = list(python_texts("omni_humanoid_core/x.py", source))
    assert problems(texts, _FAKE_RESOLVER) == [
        "omni_humanoid_core/x.py:2: 'PAPER_NOTES.md' is no file of the repository",
        "omni_humanoid_core/x.py:2: 'docs/gone.md' is no file of the repository",
        "omni_humanoid_core/x.py:1: 'DESIGN.md' is no file of the repository",
        "omni_humanoid_core/x.py:4: '../shared/STYLE.md' points outside the repository",
        "omni_humanoid_core/x.py:5: docs/plant.md has no heading #gain",
    ]


def test_an_ambiguous_tail_does_not_resolve() -> None:
    assert _md("`goals.py` and `omni_humanoid_core/bag/goals.py`") == []
    assert _md("`bag/goals.py`") == [
        "docs/guide.md:7: 'bag/goals.py' is no file of the repository"]


@pytest.mark.parametrize(("heading", "anchor"), [
    ("Cascade (Props. 5-7, Table 1, Def. 4)", "cascade-props-5-7-table-1-def-4"),
    ("A time-optimal reference (an option, not the paper's)",
     "a-time-optimal-reference-an-option-not-the-papers"),
    ("`/goal_path` and *friends*", "goal_path-and-friends"),
    ("[Links](x.md) in a heading", "links-in-a-heading"),
    ("Rates: 10 → 250 Hz", "rates-10--250-hz"),
])
def test_slug_follows_githubs_rules(heading: str, anchor: str) -> None:
    assert slug(heading) == anchor
