"""The README's ten-minute tour, run end to end as a newcomer would: each step's command exactly as
the README writes it (read from the README, not copied here), through the shell, in a fresh
working folder with relative paths; the browser steps in Debian's chromium against the real
`annotate serve`. Each printed line the README shows must appear in what the command printed,
with its numbers and <placeholders> free."""
from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from playwright.sync_api import expect, sync_playwright

from doc_commands import ROOT, code_blocks

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"]
STEP = re.compile(r"^### (\d+)\. ")
ARTIFACTS = Path(__file__).parent / "artifacts"


def tour_steps(readme: Path = ROOT / "README.md") -> list[tuple[str, str, list[str]]]:
    """[(title, command, expected lines)] from the README's tour section, in order."""
    lines = readme.read_text(encoding="utf-8").splitlines()
    start = lines.index("## A ten-minute tour")
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("## "))
    headings = [(i + 1, lines[i][4:]) for i in range(start, end) if STEP.match(lines[i])]
    blocks = [b for b in code_blocks(readme) if start < b.line <= end]
    steps = []
    for k, (line, title) in enumerate(headings):
        stop = headings[k + 1][0] if k + 1 < len(headings) else end + 1
        mine = [b for b in blocks if line < b.line < stop]
        command = next(b.text.strip() for b in mine if b.lang == "bash")
        shown = next((b.text for b in mine if b.lang == "text"), "")
        steps.append((title, command, [s for s in shown.splitlines() if s.strip()]))
    return steps


def pattern(shown: str) -> re.Pattern:
    """A shown line as a regex: numbers and <placeholders> match any value."""
    out, pos = "", 0
    for m in re.finditer(r"<[^>]+>|\d[\d.,]*", shown):
        out += re.escape(shown[pos:m.start()]) + (r"\S+" if m.group().startswith("<")
                                                    else r"[\d.,]+")
        pos = m.end()
    return re.compile(out + re.escape(shown[pos:]))


def check_printed(title: str, printed: str, expected: list[str]) -> None:
    for shown in expected:
        rx = pattern(shown.strip())
        assert any(rx.fullmatch(line.strip()) for line in printed.splitlines()), \
            f"step {title!r}: the README shows {shown!r}, the command printed:\n{printed}"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def shell(command: str, cwd: Path, env: dict) -> subprocess.CompletedProcess:
    r = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, f"{command!r} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return r


def trial_target(db: Path, idx: int) -> tuple[str, str, bool]:
    from annotate.db import connect
    conn = connect(str(db))
    try:
        row = conn.execute(
            "SELECT scene_id, target_id, practice FROM trial_items WHERE idx = ? AND session_id ="
            " (SELECT id FROM sessions ORDER BY rowid DESC LIMIT 1)", (idx,)).fetchone()
        return row["scene_id"], row["target_id"], bool(row["practice"])
    finally:
        conn.close()


def take_part(page, base: str, code: str, ds: Path, wrong_every: int) -> int:
    """A subject from the invite link to the debrief; returns how many trials were answered."""
    from scenegen.dataset import Dataset
    scenes = Dataset(ds).scene_index()
    page.goto(f"{base}/join/{code}")
    page.click("#start")
    page.check("#consent-box")
    page.click("#consent")
    page.click("#begin")  # the instructions come first
    idx = 0
    while True:
        page.wait_for_selector(f'#scene[data-ready="{idx}"], #score, #transition:not([hidden])')
        if page.locator("#score").count():
            return idx
        if page.locator("#transition").is_visible():
            page.click("#start-scored")  # the end of practice has its own screen
            continue
        scene_id, target_id, practice = trial_target(ds / "annotate.sqlite3", idx)
        scene = scenes[scene_id]
        objects = scene["objects"]
        wrong = not practice and wrong_every and idx % wrong_every == 0 and len(objects) > 1
        obj = next(o for o in objects if (o["object_id"] != target_id) == bool(wrong))
        x, y, w, h = obj["bbox"]
        box = page.locator("#scene").bounding_box()
        sx, sy = box["width"] / scene["width"], box["height"] / scene["height"]
        page.mouse.click(box["x"] + (x + w / 2) * sx, box["y"] + (y + h / 2) * sy)
        if practice:
            expect(page.locator("#feedback")).to_be_visible()
            page.click("#continue")
        idx += 1


def browser_steps(base: str, codes: dict[str, str], ds: Path) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        page = browser.new_context().new_page()
        page.goto(f"{base}/join/{codes['annotator']}")
        page.click("#start")
        page.click("#begin")
        page.wait_for_selector("#scene[data-ready]")
        image = page.evaluate("document.querySelector('#scene img, img#scene, #scene') && "
                              "[...document.images].map(i => i.naturalWidth)")
        assert image and all(w > 0 for w in image), "the task page shows no image"
        page.screenshot(path=str(ARTIFACTS / "tour-annotator.png"))
        page.fill("#text", "the thing in the picture with the frame around it, please")
        page.keyboard.press("Control+Enter")
        expect(page.locator("#progress")).to_contain_text("2 of")
        for k in range(2):  # two subjects, each in a browser profile of their own
            page = browser.new_context().new_page()
            answered = take_part(page, base, codes["subject"], ds, wrong_every=0 if k == 0 else 4)
            assert answered == 12
            page.screenshot(path=str(ARTIFACTS / f"tour-subject-{k + 1}-debrief.png"))
        browser.close()


def test_the_tour_reads_as_steps():
    steps = tour_steps()
    assert [t.split()[1] for t, _, _ in steps][:3] == ["Generate", "Write", "Draw"]
    assert all(cmd.count("\n") == 0 for _, cmd, _ in steps), "one command a step"
    assert pattern("made 20 in 9.2 s").fullmatch("made 20 in 11.7 s")
    assert not pattern("0 human or imported kept").fullmatch("3 human kept")


def test_the_readme_tour_runs_end_to_end(tmp_path):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    codes: dict[str, str] = {}
    for title, command, expected in tour_steps():
        if command.startswith("annotate serve"):
            port = free_port()  # the README's port may be taken on a shared machine
            command = re.sub(r"--port \d+", f"--port {port}", command)
            server = subprocess.Popen(["bash", "-c", f"exec {command}"], cwd=tmp_path, env=env,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            try:
                printed = server.stdout.readline()
                # Keep reading what it prints after that line: a full pipe would block the
                # server's writes, and with them its Ctrl+C below.
                tail: list[str] = []
                threading.Thread(target=lambda: tail.extend(server.stdout), daemon=True).start()
                check_printed(title, printed.replace(f":{port}/", ":8000/"), expected)
                base = f"http://127.0.0.1:{port}"
                for _ in range(100):
                    try:
                        socket.create_connection(("127.0.0.1", port), timeout=1).close()
                        break
                    except OSError:
                        time.sleep(0.1)
                browser_steps(base, codes, tmp_path / "data" / "tour")
            finally:
                server.send_signal(signal.SIGINT)  # Ctrl+C, as the README says
                try:
                    server.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    server.kill()
                    pytest.fail("annotate serve did not stop on Ctrl+C within 20 s; it printed:\n"
                                + "".join(tail[-30:]))
            continue
        printed = shell(command, tmp_path, env).stdout
        ARTIFACTS.mkdir(exist_ok=True)  # what each step printed, to bring the README's up to date
        (ARTIFACTS / f"tour-step-{title.split('.')[0]}.txt").write_text(f"$ {command}\n{printed}")
        check_printed(title, printed, expected)
        if command.startswith("annotate invite"):
            kind = re.search(r"--kind (\w+)", command).group(1)
            codes[kind] = re.search(r"/join/(\S+)", printed).group(1)
    report = tmp_path / "data" / "tour" / "report"
    assert (report / "report.html").stat().st_size > 0
    assert "2 subjects" in (report / "report.md").read_text()
