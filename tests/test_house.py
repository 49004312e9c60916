"""House rules that keep the repository readable and self-contained: a short README, files one
can read in a sitting, a data contract that documents every field the validators check, and
nothing that points outside the repository."""
from __future__ import annotations

import re
import subprocess

from doc_commands import ROOT, doc_files

SOURCE = (".py", ".sh", ".js", ".html", ".css", ".sql")


def tracked() -> list[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:  # not a git checkout (an unpacked archive): every file counts
        return [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()
                and ".venv" not in p.parts and ".git" not in p.parts]
    return out.stdout.split()


def validated_fields() -> set[str]:
    text = (ROOT / "scenegen" / "records.py").read_text()
    fields = set(re.findall(r'_need\(\w+, "(\w+)"', text))
    for group in re.findall(r"for k in \(([^)]*)\)", text):
        fields |= set(re.findall(r'"(\w+)"', group))
    return fields


def test_the_readme_is_short():
    assert (ROOT / "README.md").stat().st_size <= 25_000


def test_no_source_file_is_over_500_lines():
    long = {}
    for name in tracked():
        if name.endswith(SOURCE) and (ROOT / name).is_file():
            n = len((ROOT / name).read_text(encoding="utf-8", errors="replace").splitlines())
            if n > 500:
                long[name] = n
    assert long == {}


def test_the_dataset_format_documents_every_validated_field():
    fields = validated_fields()
    assert {"scene_id", "visible_fraction", "rt_ms", "predicted_source_id", "base_seed",
            "asset", "colors"} <= fields  # the parse of records.py found its checks
    doc = (ROOT / "docs" / "dataset-format.md").read_text(encoding="utf-8")
    assert sorted(f for f in fields if f"`{f}`" not in doc) == []


def test_nothing_points_outside_the_repository():
    outside = re.compile(r"\.\./shared|DESIGN(\.md| §)")
    found = [name for name in tracked() if (ROOT / name).is_file()
             and outside.search((ROOT / name).read_text(encoding="utf-8", errors="ignore"))]
    assert found == []


def test_no_doc_or_evidence_names_a_work_session():
    """README, docs/ and every tracked text beside them: benchmarks' results and READMEs too."""
    session = re.compile(r"\b[Ss]essions? \d+|\b(this|last|previous|next|a later) session\b")
    texts = {*doc_files(), *(ROOT / n for n in tracked()
                             if n.endswith((".md", ".txt", ".csv")) and (ROOT / n).is_file())}
    found = [f"{p.relative_to(ROOT)}: {m.group()}" for p in sorted(texts)
             for m in session.finditer(p.read_text(encoding="utf-8", errors="ignore"))]
    assert found == []


def test_ci_runs_the_readme_test_command_verbatim():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    command = next(line for line in readme.splitlines() if "pytest" in line
                   and line.startswith("(command -v chromium"))
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1] == command


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def test_every_link_in_the_docs_resolves():
    link = re.compile(r"\]\(([^)\s]+)\)")
    broken = []
    for page in doc_files():
        text = page.read_text(encoding="utf-8")
        for target in link.findall(text):
            if re.match(r"^[a-z]+://", target) or target.startswith("mailto:"):
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.name}: {target}")
            elif anchor and dest.suffix == ".md":
                heads = {_slug(h) for h in re.findall(r"^#+ (.+)$", dest.read_text(encoding="utf-8"),
                                                        re.M)}
                if anchor not in heads:
                    broken.append(f"{page.name}: {target} (no such heading)")
    assert broken == []
