"""Every shell command and Python block of README.md and docs/*.md runs, and says what it claims.

A page's blocks run in order in a fresh temporary folder holding copies of ``ssp/``, ``sweeps/``,
``examples/`` and the FMUs (built once per session), as a user in a checkout would run them:

- ``console``/``bash`` blocks: each ``$ `` line is a command (a trailing backslash continues it),
  run by bash, which must exit 0; the lines after it without ``$ `` are its expected output, each
  found in what the command printed (``...`` stands for any text);
- ``python`` blocks: each runs by itself in a new interpreter in the page's folder; a claim of the
  text is an ``assert`` in the block;
- a block after the line ``<!-- not executed: REASON -->`` is counted, not run;
- ``text``, ``toml``, ``xml``, ``c``, ``json`` blocks are data.

To keep the runs short every ``quadsim run`` and ``quadsim truth`` that gives no stop time gets
``--stop-time 2`` (or ``QUADSIM_DOCS_STOP_TIME``; a stop time the page gives is kept, so that its
``--at`` times stay inside the run), and every ``quadsim sweep`` ``--max-runs 2``
(docs/contributing.md says so to the writers of the pages).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN = {"console", "bash", "sh", "shell", "python"}
DATA = {"text", "toml", "xml", "c", "json", "yaml", "ini", "matlab", "output"}
NOT_EXECUTED = re.compile(r"^<!-- not executed: (?P<reason>.+?) -->$")
COMMAND_LIKE = re.compile(r"^(\$ |quadsim |python |pip |import |from \S+ import )")
STOP_TIME = float(os.environ.get("QUADSIM_DOCS_STOP_TIME", "2"))
TIMEOUT = 600  # s per command: a shortened flight takes seconds; a hang must not last forever


@dataclass
class Block:
    page: str
    line: int          # 1-based line of the opening fence
    lang: str
    body: str
    skipped: str | None  # the reason of a <!-- not executed --> mark, else None

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown page, with their language and mark."""
    out: list[Block] = []
    lines = path.read_text(encoding="utf-8").split("\n")
    i = 0
    while i < len(lines):
        m = re.match(r"^(\s*)```(\S*)", lines[i])
        if not m:
            i += 1
            continue
        start, lang, body = i, m.group(2).lower(), []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith("```"):
            body.append(lines[i][len(m.group(1)):])
            i += 1
        previous = next((lines[j].strip() for j in range(start - 1, -1, -1) if lines[j].strip()),
                        "")
        mark = NOT_EXECUTED.match(previous)
        out.append(Block(str(path.relative_to(ROOT)), start + 1, lang, "\n".join(body),
                         mark.group("reason") if mark else None))
        i += 1
    return out


def all_blocks() -> list[Block]:
    return [b for p in pages() for b in blocks(p)]


def runnable(block: Block) -> bool:
    return block.lang in RUN and block.skipped is None


def commands(body: str) -> list[tuple[str, list[str]]]:
    """(command, expected output lines) of a shell block."""
    out: list[tuple[str, list[str]]] = []
    continued = False
    for line in body.split("\n"):
        if continued:
            out[-1] = (out[-1][0] + "\n" + line, out[-1][1])
        elif line.startswith("$ "):
            out.append((line[2:], []))
        elif line.strip() and out:
            out[-1][1].append(line.strip())
        elif line.strip():
            raise AssertionError(f"a shell line outside a command: {line!r} (start it with '$ ')")
        continued = line.rstrip().endswith("\\")
    return out


def shorten(command: str, stop: float = STOP_TIME) -> str:
    """``command`` with its flights of no given stop time cut to ``stop`` seconds and its sweeps
    to two runs."""
    def flight(m: re.Match) -> str:
        segment = m.group(0)
        if re.search(r"--stop-time[ =]\S+", segment) or re.search(r"--help\b", segment):
            return segment
        return f"{segment.rstrip()} --stop-time {stop:g} "

    command = re.sub(r"quadsim (?:run|truth)\b[^;&|#\n\\]*", flight, command)
    return re.sub(r"(quadsim sweep\b[^;&|#\n\\]*)",
                  lambda m: m.group(1).rstrip() + " --max-runs 2 ", command)


def matches(expected: str, printed: str) -> bool:
    pattern = ".*".join(re.escape(part) for part in expected.split("..."))
    return re.search(pattern, printed) is not None


# -- the bookkeeping (no run) -----------------------------------------------------------------

def test_every_command_block_is_run_or_marked() -> None:
    found = all_blocks()
    problems = []
    for b in found:
        if b.lang in RUN or b.lang in DATA:
            if b.lang in RUN and b.skipped is None and b.lang != "python":
                commands(b.body)  # raises on a line that is neither a command nor output
            continue
        if b.lang == "" and any(COMMAND_LIKE.match(line) for line in b.body.split("\n")):
            problems.append(f"{b.where}: an unlabelled block of commands: label it console or "
                            "python (or mark it <!-- not executed: REASON -->)")
        elif b.lang not in ("",):
            problems.append(f"{b.where}: unknown block language {b.lang!r}")
    assert not problems, "\n".join(problems)
    run = [b for b in found if runnable(b)]
    marked = [b for b in found if b.skipped is not None]
    # the count is part of the check: the README's examples alone are seven blocks
    assert len(run) >= 7, [b.where for b in run]
    sys.stderr.write(f"{len(run)} blocks run, {len(marked)} marked not executed:\n" + "".join(
        f"  {b.where}: {b.skipped}\n" for b in marked))


def test_shorten_cuts_flights_and_sweeps() -> None:
    assert shorten("quadsim run") == "quadsim run --stop-time 2 "
    assert shorten("quadsim run circle --no-plots  # a") == \
        "quadsim run circle --no-plots --stop-time 2 # a"
    assert shorten("quadsim run x --stop-time 60") == "quadsim run x --stop-time 60"
    assert shorten("quadsim sweep s.toml --workers 2") == "quadsim sweep s.toml --workers 2 " \
        "--max-runs 2 "
    assert matches("...tracking.png...", "a\ntracking.png\nb") and not matches("x...y", "yx")


# -- running the pages ------------------------------------------------------------------------

@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The pythonfmu and native FMUs, built once for every page."""
    out = tmp_path_factory.mktemp("docs-fmus") / "fmus"
    for extra in ([], ["--native", "--out", str(out / "native")]):
        subprocess.run([sys.executable, "-m", "quadsim", "build", *(extra or ["--out", str(out)])],
                       check=True, capture_output=True, timeout=TIMEOUT)
    return out


def _folder(tmp: Path, fmus: Path) -> Path:
    for name in ("ssp", "sweeps", "examples"):
        shutil.copytree(ROOT / name, tmp / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(fmus, tmp / "fmus")
    return tmp


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


def _run_shell(block: Block, cwd: Path) -> None:
    for command, expected in commands(block.body):
        shortened = shorten(command)
        done = subprocess.run(["bash", "-c", shortened], cwd=cwd, env=_environment(),
                              capture_output=True, text=True, timeout=TIMEOUT)
        printed = done.stdout + done.stderr
        assert done.returncode == 0, (f"{block.where}: `{shortened}` exited {done.returncode}:"
                                      f"\n{printed[-3000:]}")
        for line in expected:
            assert matches(line, printed), f"{block.where}: `{shortened}` did not print " \
                f"{line!r}:\n{printed[-3000:]}"


def _run_python(block: Block, cwd: Path) -> None:
    source = cwd / f"block_{block.line}.py"
    source.write_text(block.body + "\n", encoding="utf-8")
    done = subprocess.run([sys.executable, source.name], cwd=cwd, env=_environment(),
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert done.returncode == 0, f"{block.where}: the Python block failed:\n" \
        f"{(done.stdout + done.stderr)[-3000:]}"


PAGES_WITH_RUNS = [p for p in pages() if any(runnable(b) for b in blocks(p))]


@pytest.mark.integration
@pytest.mark.native
@pytest.mark.cluster  # the studies page's sweeps start Dask workers
@pytest.mark.parametrize("page", PAGES_WITH_RUNS, ids=[str(p.relative_to(ROOT))
                                                       for p in PAGES_WITH_RUNS])
def test_page_examples_run(page: Path, built_fmus: Path, tmp_path: Path) -> None:
    cwd = _folder(tmp_path, built_fmus)
    for block in blocks(page):
        if not runnable(block):
            continue
        if block.lang == "python":
            _run_python(block, cwd)
        else:
            _run_shell(block, cwd)
