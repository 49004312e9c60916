"""End to end in a real browser: Debian's chromium driven by Playwright, against waitress.

Screenshots of each step land in tests/artifacts/ (kept by CI as test artifacts).
"""
from __future__ import annotations

import shutil
import socket
import threading
from pathlib import Path

import pytest
from playwright.sync_api import expect, sync_playwright

from annotate import create_app
from scenegen.dataset import Dataset

ARTIFACTS = Path(__file__).parent / "artifacts"
expect.set_options(timeout=15_000)  # a busy 2-core CI machine can be slow to paint
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"]


@pytest.fixture(scope="module")
def server(ann_dataset, tmp_path_factory):
    import waitress
    from conftest import Actions
    root = tmp_path_factory.mktemp("e2e")
    ds = root / "ds"
    shutil.copytree(ann_dataset, ds)
    app = create_app({"DATASET": str(ds), "DATABASE": str(root / "e2e.sqlite3"),
                      "SECRET_KEY": "e2e", "K_PER_TARGET": 2, "ANNOTATOR_QUOTA": 4})
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    srv = waitress.create_server(app, host="127.0.0.1", port=port, threads=4)
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{port}", Actions(app), ds
    srv.close()


@pytest.fixture(scope="module")
def browser():
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def shot(page, name):
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)


def test_annotator_writes_with_ctrl_enter_and_skips(server, browser):
    base, act, _ = server
    code = act.invite("annotator")
    page = browser.new_page()
    page.goto(f"{base}/join/{code}")
    page.click("#start")
    expect(page.locator("h1")).to_have_text("Write fetching instructions")
    shot(page, "annotate-1-instructions")
    page.click("#begin")
    expect(page.locator("#progress")).to_have_text("1 of 4")
    page.wait_for_selector("#scene[data-ready]")
    shot(page, "annotate-2-task")
    page.fill("#text", "Bring me the object framed in the picture, please")
    page.keyboard.press("Control+Enter")
    expect(page.locator("#progress")).to_have_text("2 of 4")
    page.fill("#text", "no")
    page.keyboard.press("Control+Enter")
    expect(page.locator("#message")).to_contain_text("too short")
    shot(page, "annotate-3-too-short")
    page.select_option("#skip-reason", "ambiguous")
    page.click("#skip")
    expect(page.locator("#progress")).to_have_text("3 of 4")
    rows = act.db().execute("SELECT status, skip_reason FROM assignments ORDER BY id").fetchall()
    assert [tuple(r) for r in rows[:2]] == [("done", None), ("skipped", "ambiguous")]
    text = act.db().execute("SELECT text FROM instructions").fetchone()[0]
    assert text == "Bring me the object framed in the picture, please"
    page.close()


def click_target(page, act, ds, idx):
    """Click trial idx's target (at the point pickable_point gives), once the trial is painted."""
    from annotate.data import DatasetView
    from participant_helpers import pickable_point
    row = act.db().execute("SELECT scene_id, target_id FROM trial_items WHERE idx = ? "
                           "ORDER BY rowid DESC LIMIT 1", (idx,)).fetchone()
    scene = Dataset(ds).scene_index()[row["scene_id"]]
    x, y = pickable_point(DatasetView.load(ds), row["scene_id"], row["target_id"])
    page.wait_for_selector(f'#scene[data-ready="{idx}"]')
    box = page.locator("#scene").bounding_box()
    sx, sy = box["width"] / scene["width"], box["height"] / scene["height"]
    page.mouse.click(box["x"] + x * sx, box["y"] + y * sy)


def test_subject_practice_trials_reload_and_debrief(server, browser):
    base, act, ds = server
    act.study(trials=3, practice=1, catch=1)
    code = act.invite("subject")
    page = browser.new_page()
    page.goto(f"{base}/join/{code}")
    page.click("#start")
    page.check("#consent-box")
    shot(page, "trial-1-consent")
    page.click("#consent")
    page.click("#begin")  # the instructions come first
    expect(page.locator("#progress")).to_have_text("practice 1 of 1")
    click_target(page, act, ds, 0)
    expect(page.locator("#feedback")).to_contain_text("Correct!")
    shot(page, "trial-2-practice-feedback")
    page.click("#continue")
    page.click("#start-scored")  # the end of practice has its own screen
    expect(page.locator("#progress")).to_have_text("trial 1 of 3")
    click_target(page, act, ds, 1)
    expect(page.locator("#progress")).to_have_text("trial 2 of 3")
    page.reload()  # mid-study: the server says where to go on
    expect(page.locator("#progress")).to_have_text("trial 2 of 3")
    shot(page, "trial-3-resumed")
    for idx in (2, 3):
        click_target(page, act, ds, idx)
        if idx == 2:
            expect(page.locator("#progress")).to_have_text("trial 3 of 3")
    expect(page.locator("#score")).to_have_text("You found 3 of 3 objects.")
    shot(page, "trial-4-debrief")
    rts = [r[0] for r in act.db().execute("SELECT rt_ms FROM responses")]
    assert len(rts) == 4 and all(0 < rt < 60_000 for rt in rts)
    page.close()


def test_admin_logs_in_and_exports(server, browser):
    base, act, ds = server
    from annotate.auth import create_admin
    create_admin(act.db(), "admin", "correct horse")
    page = browser.new_page()
    page.goto(f"{base}/admin/")
    page.fill("input[name=username]", "admin")
    page.fill("input[name=password]", "correct horse")
    page.click("button[type=submit]")
    expect(page.locator("h1")).to_contain_text("dashboard")
    expect(page.locator("#subjects")).to_contain_text("p01")
    shot(page, "admin-1-dashboard")
    page.click("#export-dataset")
    expect(page.locator("#export-result")).to_contain_text("1 instructions and 4 trials written")
    shot(page, "admin-2-exported")
    d = Dataset(ds)
    assert len(d.trials()) == 4 and sum(i["origin"] == "human" for i in d.instructions()) == 1
    page.close()
