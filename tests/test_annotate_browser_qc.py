"""The annotation page's quality aids in a real browser (chromium via Playwright, the fixtures
of test_annotate_browser.py, a server of its own): frames with a dark halo, the zoom on the
target, the too-small reason with a note, and undo of the last skip; then the admin's review
buttons.  Screenshots land in tests/artifacts/annotate-qc-*.png."""
from __future__ import annotations

from playwright.sync_api import expect

from scenegen.dataset import Dataset
from test_annotate_browser import ARTIFACTS, browser, server, shot  # noqa: F401 (fixtures)

PIXEL = """([id, x, y]) => Array.from(document.getElementById(id).getContext('2d')
    .getImageData(Math.round(x), Math.round(y), 1, 1).data)"""


def current_target(act, ds, assignment_id):
    row = act.db().execute("SELECT t.scene_id, t.object_id FROM assignments a JOIN targets t ON "
                           "t.id = a.target_id WHERE a.id = ?", (assignment_id,)).fetchone()
    scene = Dataset(ds).scene_index()[row["scene_id"]]
    return next(o["bbox"] for o in scene["objects"] if o["object_id"] == row["object_id"])


def test_halo_zoom_too_small_note_and_undo(server, browser):  # noqa: F811
    base, act, ds = server
    code = act.invite("annotator")
    page = browser.new_page(viewport={"width": 1000, "height": 1100})
    page.goto(f"{base}/join/{code}")
    page.click("#start")
    page.click("#begin")
    expect(page.locator("#progress")).to_have_text("1 of 4")
    first = int(page.wait_for_selector("#scene[data-ready]").get_attribute("data-ready"))
    x, y, w, h = current_target(act, ds, first)
    # The frame: magenta on the box line, a dark halo just outside it (line 3 px, halo 7 px).
    side = x - 3 if x >= 4 else x + w + 2
    edge = x if x >= 4 else x + w
    r, g, b, a = page.evaluate(PIXEL, ["overlay", edge, y + h / 2])
    assert r > 200 and g < 80 and b > 180 and a == 255, (r, g, b, a)
    r, g, b, a = page.evaluate(PIXEL, ["overlay", side, y + h / 2])
    assert max(r, g, b) < 60 and a > 180, (r, g, b, a)

    expect(page.locator("#zoom-panel")).to_be_hidden()
    expect(page.locator("#undo-skip")).to_be_hidden()  # nothing skipped yet
    page.click("#zoom")
    expect(page.locator("#zoom-panel")).to_be_visible()
    sx, sy, crop = map(float, page.get_attribute("#zoom-view", "data-crop").split(","))
    assert sx <= x and sy <= y and x + w <= sx + crop + 1 and y + h <= sy + crop + 1
    scale = 360 / crop
    assert scale > 1.5  # enlarged
    r, g, b, a = page.evaluate(PIXEL, ["zoom-view", (x - sx) * scale, (y + h / 2 - sy) * scale])
    assert r > 200 and g < 80 and b > 180, (r, g, b)  # the target's frame, in the crop
    inside = page.evaluate(PIXEL, ["zoom-view", (x + w / 2 - sx) * scale, (y + h / 2 - sy) * scale])
    assert inside[3] == 255  # the image itself is drawn there
    shot(page, "annotate-qc-1-halo-and-zoom")
    page.locator(".stage").screenshot(path=str(ARTIFACTS / "annotate-qc-2-frames.png"))
    page.locator("#zoom-view").screenshot(path=str(ARTIFACTS / "annotate-qc-3-zoom.png"))
    page.keyboard.press("Alt+z")  # from inside the text box
    expect(page.locator("#zoom-panel")).to_be_hidden()
    page.locator("#progress").click()  # out of the text box, a plain Z toggles it
    page.keyboard.press("z")
    expect(page.locator("#zoom-panel")).to_be_visible()
    assert page.input_value("#text") == ""

    page.select_option("#skip-reason", "too_small")
    page.fill("#skip-note", "far too tiny \u202eto see\u202c here")
    page.click("#skip")
    expect(page.locator("#progress")).to_have_text("2 of 4")
    expect(page.locator("#undo-skip")).to_be_visible()
    row = act.db().execute("SELECT status, skip_reason, skip_note FROM assignments WHERE id = ?",
                           (first,)).fetchone()
    assert tuple(row) == ("skipped", "too_small", "far too tiny to see here")
    shot(page, "annotate-qc-4-skipped")
    page.click("#undo-skip")
    expect(page.locator("#progress")).to_have_text("1 of 4")
    page.wait_for_selector(f'#scene[data-ready="{first}"]')
    expect(page.locator("#undo-skip")).to_be_hidden()
    assert act.db().execute("SELECT status FROM assignments WHERE id = ?",
                            (first,)).fetchone()[0] == "reserved"
    page.fill("#text", "Bring me the tiny object at the back of that box")
    page.keyboard.press("Control+Enter")
    expect(page.locator("#progress")).to_have_text("2 of 4")
    # The next task's arrival clears the form: write the note once it is there.
    page.wait_for_function("f => { const s = document.querySelector('#scene');"
                           " return s && s.dataset.ready && s.dataset.ready !== f; }",
                           arg=str(first))
    page.fill("#skip-note", "which of the two?")
    page.click("#skip")  # one for the admin's review queue
    expect(page.locator("#progress")).to_have_text("3 of 4")
    page.close()


def test_admin_rejects_and_resolves_with_the_buttons(server, browser):  # noqa: F811
    base, act, _ = server
    from annotate.auth import create_admin
    create_admin(act.db(), "admin", "correct horse")
    ann = act.db().execute("SELECT COUNT(*) FROM instructions").fetchone()[0]
    assert ann >= 1
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    page.goto(f"{base}/admin/")
    page.fill("input[name=username]", "admin")
    page.fill("input[name=password]", "correct horse")
    page.click("button[type=submit]")
    iid = act.db().execute("SELECT instruction_id FROM instructions").fetchone()[0]
    row = page.locator(f"#review-{iid}")
    row.locator("button[value=reject]").click()
    expect(page.locator(f"#review-{iid}")).to_have_class("review-rejected")
    queue = page.locator("#skipped")
    expect(queue).to_contain_text("which of the two?")
    queue.locator("input[name=note]").first.fill("fine as it is")
    queue.locator("button.resolve-skip").first.click()
    expect(page.locator("#skipped")).not_to_contain_text("which of the two?")
    assert act.db().execute("SELECT resolution FROM assignments WHERE resolved_at IS NOT NULL"
                            ).fetchone()[0] == "fine as it is"
    page.locator("#settings-form input[name=k]").fill("3")
    page.click("#save-settings")
    expect(page.locator("#settings-form input[name=k]")).to_have_value("3")
    assert act.db().execute("SELECT value FROM settings WHERE key = 'qc.k'").fetchone()[0] == "3"
    page.locator("#quality").screenshot(path=str(ARTIFACTS / "annotate-qc-5-dashboard.png"))
    page.close()
