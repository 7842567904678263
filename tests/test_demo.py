"""The main job end to end (quick setting): files, report, the paper's claim measured, and
the report opened from the file system in a real browser (headless Chromium)."""

import importlib.util
import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d.app.cli import app
from eri3d.app.demo import CASES, DemoSettings

pytestmark = [pytest.mark.gl, pytest.mark.slow]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    result = CliRunner().invoke(app, ["demo", "--quick", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out, result


@pytest.fixture(scope="module")
def demo_out(demo_run):
    out, result = demo_run
    return out, result.output


def test_a_piped_demo_prints_a_line_per_step_and_its_table_whole(demo_run):
    _, result = demo_run
    steps = [line for line in result.stderr.splitlines() if line.startswith("eri3d demo: [")]
    total = DemoSettings.quick().steps()
    assert len(steps) == total and steps[-1].startswith(f"eri3d demo: [{total}/{total}] "), steps[-3:]
    table = [line for line in result.stdout.splitlines() if "frown_on_smile" in line]
    assert table and "…" not in result.stdout  # not cut to 80 columns


def test_demo_writes_every_figure_and_table(demo_out):
    out, output = demo_out
    shadings = DemoSettings().shadings
    names = {f"{c.name}_{s}.png" for c in CASES for s in shadings} | {f"{c.name}_texture.png" for c in CASES}
    assert names <= {p.name for p in out.glob("*.png")}
    doc = json.loads((out / "scores.json").read_text())
    assert len(doc["image_space"]) == len(CASES) * len(shadings) * 2  # face and expression region
    assert {r["case"] for r in doc["texture_space"]} == {c.name for c in CASES}
    assert len(doc["headline"]) == len(CASES) and doc["relighting"]
    assert (out / "scores.csv").read_text().count("\n") == len(doc["image_space"]) + 1
    # the pages embed their models and three.js (its licence in a comment): no copy beside them
    assert not list(out.glob("*.glb")) and not list(out.glob("*.js")) and not list(out.glob("vendor*"))
    for page in ("index.html", "wrinklemaps.html"):
        assert "The MIT License" in (out / page).read_text()
    assert output.strip().splitlines()[-1].endswith(str(out.resolve()))
    assert not list(out.parent.glob(".eri3d-partial-*"))  # the staging folder is gone


def test_html_references_and_embeds_every_figure(demo_out):
    out, _ = demo_out
    page = (out / "index.html").read_text()
    linked = set(re.findall(r'href="([^"]+\.png)"', page))
    assert linked == {p.name for p in out.glob("*.png")}
    assert page.count("data:image/") == len(linked)  # self-contained
    assert "http://" not in page.replace("http://www.w3.org", "") and "https://" not in page


@pytest.mark.parametrize("case", ["smile", "frown"])
def test_eri_beats_geometric_warp_in_the_expression_region_under_lambert(demo_out, case):
    """The paper's claim on ground truth: with the ERI, B' is closer to the rendered truth
    than B_g (geometric warping alone) where the expression's wrinkles are -- in image
    space and in texture space."""
    out, _ = demo_out
    doc = json.loads((out / "scores.json").read_text())
    (row,) = [
        r for r in doc["image_space"] if r["case"] == case and r["shading"] == "lambert" and r["region"] == "expression"
    ]
    assert row["pixels"] > 100
    assert row["psnr_eri"] > row["psnr_geometric"] + 0.5, row
    (tex,) = [
        r
        for r in doc["texture_space"]
        if r["case"] == case and r["method"] == "shaded (b)" and r["view"] == "front" and r["region"] == "expression"
    ]
    assert tex["psnr_eri"] > tex["psnr_geometric"] + 1.0, tex


def test_report_carries_the_validation_summary_and_its_plots(demo_out):
    out, _ = demo_out
    doc = json.loads((out / "scores.json").read_text())
    checks = doc["validation"]["checks"]
    assert {c["key"] for c in checks} >= {"eq1_lambert", "eq5_reflectance", "eq8_identities", "fig13_pose"}
    assert all(c["status"] in ("pass", "skipped") for c in checks), [c["key"] for c in checks]
    page = (out / "index.html").read_text()
    assert "Validation: the paper's equations against renders" in page
    assert any(p.name.startswith("validate_eq8") for p in out.glob("*.png"))
    assert any(p.name.startswith("validate_fig13") for p in out.glob("*.png"))


def test_wrinkle_maps_beat_geometry_for_every_case_and_a_photo_drives_them(demo_out):
    """Beyond the paper: B's composed wrinkle maps are closer to the wrinkled mesh than
    geometry alone in every case's wrinkle regions (texture space, and in the rendered
    figure); with the landmarks extra the astronaut photo drives them (she smiles)."""
    out, _ = demo_out
    doc = json.loads((out / "scores.json").read_text())["wrinkle_maps"]
    assert {r["case"] for r in doc["composition"]} == {c.name for c in CASES}
    for r in doc["composition"]:
        assert r["PSNR wrinkle maps (dB)"] > r["PSNR geometry only (dB)"] + 3.0, r
    (front,) = doc["renders"]["rows"]
    assert front["psnr_maps_region"] > front["psnr_geometry_region"] + 1.0, front
    assert (out / f"wrinkle_maps_{doc['renders']['case']}.png").is_file()
    assert "href='wrinklemaps.html'" in (out / "index.html").read_text()
    assert 'id="wm-data"' in (out / "wrinklemaps.html").read_text()  # the slider page with its GLB
    if importlib.util.find_spec("mediapipe") is None:
        assert doc["photo"] is None and "pip install 'eri3d[landmarks]'" in doc["photo_skipped"]
        return
    w = doc["photo"]["weights"]
    assert w["mouthSmileLeft"] > 0.6 and w["mouthSmileRight"] > 0.6  # MediaPipe: 0.90
    assert (out / "photo_detection.png").is_file() and (out / "photo_wrinkle_maps.png").is_file()
    assert "Driven by a photo" in (out / "index.html").read_text()


def test_rebaking_removes_the_lighting_limitation(demo_out):
    """Section 7: under B's changed lights, the ERI re-baked under them beats the one baked
    under A's lights, for every measured case and change."""
    out, _ = demo_out
    rows = [r for r in json.loads((out / "scores.json").read_text())["relighting"] if r["region"] == "expression"]
    by = {(r["case"], r["view"], r["method"]): r["psnr_eri"] for r in rows}
    keys = {(c, v) for c, v, _ in by}
    assert keys
    for c, v in keys:
        assert by[(c, v, "texture, re-baked under L2")] > by[(c, v, "texture, ERI under L1")], (c, v)


def _rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i : i + 2], 16) for i in (1, 3, 5)])


def _window_shot(driver) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")).astype(int)


def _head_in_view(shot: np.ndarray, rect: dict, bg: np.ndarray) -> None:
    """The canvas ``rect`` (CSS px, device scale 1) of a window screenshot shows a head
    whole: background along its top and bottom edges (nothing cut off, the chin and neck
    inside), the face filling its middle."""
    x0, y0 = int(np.ceil(rect["left"])), int(np.ceil(rect["top"]))
    x1, y1 = int(rect["right"]), int(rect["bottom"])
    assert 0 <= y0 and y1 <= shot.shape[0] and x1 <= shot.shape[1], (rect, shot.shape)  # in the window
    canvas = shot[y0:y1, x0:x1]
    drawn = np.abs(canvas - bg).max(axis=2) > 12
    h = drawn.shape[0]
    assert drawn.mean() > 0.1, "the face fills the canvas"
    rows = np.flatnonzero(drawn.mean(axis=1) > 0.01)
    assert rows[0] > 0.02 * h and rows[-1] < 0.98 * h, (rows[0], rows[-1], h)  # head top and chin/neck inside


def test_report_opens_offline_in_chromium_with_a_live_3d_viewer(demo_out):
    """index.html from file://, waited for (the viewer's ready flag, set once a frame is on
    screen): the 3D canvas is not blank (against the background), the toggle switches B'
    between geometry only, with ERI and ground truth, the viewer fits the window with the
    whole head (chin included) in view, every figure is shown wide enough for its labels,
    nothing is fetched from the network and no console error is logged."""
    from PIL import Image

    from eri3d.app import browser
    from eri3d.app.viewer import DEFAULT_BACKGROUND
    from eri3d.io.figures import DISPLAY_WIDTH

    reason = browser.available()
    if reason:
        pytest.skip(reason)
    out, _ = demo_out
    viewer = "#viewer-b-prime"
    bg = _rgb(DEFAULT_BACKGROUND)
    with browser.chromium() as driver:
        driver.get((out / "index.html").as_uri())
        browser.wait_for(driver, "return window.viewerReady === true")
        driver.execute_script(f"document.querySelector('{viewer}').scrollIntoView()")
        browser.wait_for(driver, f"return document.querySelector('{viewer}').getBoundingClientRect().top >= 0")
        rect = driver.execute_script(f"return document.querySelector('{viewer} canvas').getBoundingClientRect()")
        _head_in_view(_window_shot(driver), rect, bg)
        shown = driver.execute_script(
            "return [...document.querySelectorAll('a > img')].map(i => [i.parentElement.getAttribute('href'),"
            " i.getBoundingClientRect().width])"
        )
        assert len(shown) == len(list(out.glob("*.png")))
        for name, width in shown:  # at least as wide as the column the figure was drawn for
            png_width = Image.open(out / name).size[0]
            assert width >= min(png_width, DISPLAY_WIDTH) - 1, (name, width, png_width)
        shots = {v: browser.show_variant(driver, viewer, v) for v in ("geometry only", "with ERI", "ground truth")}
        Image.fromarray(shots["with ERI"].astype(np.uint8)).save(out / "viewer_screenshot.png")
        for variant, img in shots.items():
            assert np.abs(img[2, 2] - bg).max() <= 3, variant  # the corner is background
            assert (np.abs(img - bg).max(axis=2) > 12).mean() > 0.15, variant  # the face fills the canvas
        h = min(img.shape[0] for img in shots.values())
        w = min(img.shape[1] for img in shots.values())
        diff = np.abs(shots["geometry only"][:h, :w] - shots["ground truth"][:h, :w]).max(axis=2)
        assert (diff > 6).mean() > 0.002  # the toggle shows another B' (measured 0.004: creases only)
        assert not browser.external_requests(driver)
        assert not browser.console_problems(driver)


def test_wrinkle_page_explains_itself_and_its_sliders_drive_the_face(demo_out):
    """wrinklemaps.html from file://: a heading, a link back to the report, all 52
    blendshapes in five groups; a slider moved with the keyboard changes the picture, reset
    brings it back; the head is whole in view and the console stays clean."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    from eri3d.app import browser
    from eri3d.faces.model import load_face_model

    reason = browser.available()
    if reason:
        pytest.skip(reason)
    out, _ = demo_out
    ready = "return document.body.dataset.state === 'ready' && window.wmReady === true"
    with browser.chromium() as driver:
        driver.get((out / "wrinklemaps.html").as_uri())
        browser.wait_for(driver, ready)
        assert driver.find_element(By.TAG_NAME, "h1").text.startswith("eri3d wrinkle maps")
        back = driver.find_element(By.CSS_SELECTOR, "header a")
        assert back.get_attribute("href").endswith("/index.html") and (out / "index.html").is_file()
        groups = driver.execute_script(
            "return [...document.querySelectorAll('#wm-sliders details')].map(d => [d.querySelector('summary')"
            ".textContent, [...d.querySelectorAll('input[type=range]')].map(i => i.dataset.b)])"
        )
        assert [g.split(" (")[0] for g, _ in groups] == ["brows", "eyes", "cheeks and nose", "mouth", "jaw and tongue"]
        names = [n for _, members in groups for n in members]
        assert sorted(names) == sorted(load_face_model().blendshape_names) and len(names) == 52
        rect = driver.execute_script("return document.querySelector('#wm-canvas canvas').getBoundingClientRect()")
        neutral = _window_shot(driver)
        _head_in_view(neutral, rect, _rgb("#6b6b6b"))
        slider = driver.find_element(By.CSS_SELECTOR, 'input[data-b="mouthSmileLeft"]')
        slider.click()
        slider.send_keys(Keys.END)  # a real key press: the input event, as a user makes it
        browser.wait_for(driver, ready)
        assert slider.get_attribute("value") == "1"
        assert slider.find_element(By.XPATH, "following-sibling::output").text == "1.00"
        smiling = _window_shot(driver)
        y0, y1, x0, x1 = int(rect["top"]), int(rect["bottom"]), int(rect["left"]), int(rect["right"])
        changed = np.abs(smiling - neutral)[y0:y1, x0:x1].max(axis=2) > 12
        assert changed.mean() > 0.002, changed.mean()  # the mouth corner moved and creased
        driver.find_element(By.ID, "wm-reset").click()
        browser.wait_for(driver, ready)
        assert np.abs(_window_shot(driver) - neutral)[y0:y1, x0:x1].max() <= 2  # back to neutral
        assert slider.get_attribute("value") == "0"
        assert not browser.console_problems(driver)
        assert not browser.external_requests(driver)


def test_wrinkle_page_shows_why_when_loading_fails(demo_out, tmp_path):
    """The same page with a broken model: a visible message in place of "loading", and the
    page's state says so."""
    from selenium.webdriver.common.by import By

    from eri3d.app import browser
    from eri3d.app.viewer import packed

    reason = browser.available()
    if reason:
        pytest.skip(reason)
    out, _ = demo_out
    page = (out / "wrinklemaps.html").read_text()
    start = page.index('"glb": "') + len('"glb": "')
    broken = page[:start] + packed(b"glTF not a model") + page[page.index('"', start) :]
    (tmp_path / "broken.html").write_text(broken)
    with browser.chromium() as driver:
        driver.get((tmp_path / "broken.html").as_uri())
        browser.wait_for(driver, "return document.body.dataset.state === 'error'")
        status = driver.find_element(By.ID, "wm-status")
        assert status.is_displayed() and status.text.startswith("The 3D view could not be shown:"), status.text
