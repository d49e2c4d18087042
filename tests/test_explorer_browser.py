"""The explorer in a real browser (issue 25): JupyterLab started the way `make explore` starts it, the explorer
notebook run in headless Chromium (Debian's, driven by Playwright), the c slider moved, and the shown eps*_LMI
equal to what `certify` gives for that c, with no JavaScript error logged.

Skipped only when the browser cannot be installed (`tools/ensure_chromium.sh`, which `make test` runs), and the
skip says so."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time

import pytest
from conftest import REPO

CHROMIUM = "/usr/bin/chromium"
LMI_ROW = "ε* by the LMI"
FIND_ROW = """(name) => { const tds = [...document.querySelectorAll('td')];
  const i = tds.findIndex(t => t.textContent.trim() === name); return i >= 0 ? tds[i + 1].textContent.trim() : null; }"""
KERNEL_IDLE = """() => { const w = window.jupyterapp.shell.currentWidget;
  const k = w && w.sessionContext && w.sessionContext.session && w.sessionContext.session.kernel;
  return !!k && k.status === 'idle'; }"""
CHANGED = """([name, before]) => { const tds = [...document.querySelectorAll('td')];
  const i = tds.findIndex(t => t.textContent.trim() === name); return i >= 0 && tds[i + 1].textContent.trim() !== before; }"""


@pytest.fixture(scope="module")
def chromium() -> str:
    if not shutil.which(CHROMIUM):
        r = subprocess.run([str(REPO / "tools" / "ensure_chromium.sh")], capture_output=True, text=True)
        if r.returncode != 0 or not shutil.which(CHROMIUM):
            pytest.skip(f"the browser could not be installed (tools/ensure_chromium.sh: {r.stderr.strip()})")
    return CHROMIUM


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """JupyterLab on a free port serving the explorer notebook (converted by jupytext, as `make explore` does)."""
    folder = tmp_path_factory.mktemp("lab")
    subprocess.run([sys.executable, "-m", "jupytext", "--quiet", "--to", "ipynb", "--output",
                    str(folder / "explore.ipynb"), str(REPO / "notebooks" / "explore.py")], check=True)  # fmt: skip
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token = "exo-design-browser-test"
    log = open(folder / "lab.log", "w")  # closed at teardown
    server = subprocess.Popen([sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
                               f"--IdentityProvider.token={token}", f"--notebook-dir={folder}", "--allow-root",
                               "--LabApp.expose_app_in_browser=True"], stdout=log, stderr=subprocess.STDOUT)  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), 0.2).close()
                break
            except OSError:
                if time.monotonic() > deadline or server.poll() is not None:
                    pytest.fail(f"JupyterLab did not start: {(folder / 'lab.log').read_text()[-2000:]}")
                time.sleep(0.2)
        yield f"http://127.0.0.1:{port}/lab/tree/explore.ipynb?token={token}"
    finally:
        server.terminate()
        try:
            server.wait(15)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()


def test_moving_the_c_slider_shows_the_lmi_limit_certify_gives(chromium, lab):
    from playwright.sync_api import sync_playwright

    from exo_design.design.certificate import certify
    from exo_design.design.spec import load_design
    from exo_design.fmt import fmt

    c_new = 2.0
    expected = fmt(certify(load_design("paper", [f"uncertainty.c={c_new}"]))["lmi"]["eps_star"], "eps")
    at_start = fmt(certify(load_design("paper"))["lmi"]["eps_star"], "eps")
    assert expected != at_start  # the slider's move must show
    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, headless=True, args=["--no-sandbox"])
        try:
            page = browser.new_page()
            page.on("console", lambda m: errors.append(f"console: {m.text}") if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
            page.goto(lab)
            page.wait_for_function("window.jupyterapp !== undefined", timeout=90_000)
            page.wait_for_selector(".jp-Notebook", timeout=90_000)
            page.wait_for_function(KERNEL_IDLE, timeout=90_000)  # the notebook's kernel is up
            page.evaluate("window.jupyterapp.commands.execute('notebook:run-all-cells')")
            page.wait_for_selector(f"text={LMI_ROW}", timeout=180_000)
            assert page.evaluate(FIND_ROW, LMI_ROW) == at_start
            slider = page.locator(".widget-slider", has=page.locator("label", has_text="rate of"))
            slider.locator(".widget-readout").click()
            page.keyboard.press("Control+A")
            page.keyboard.type(str(c_new))
            page.keyboard.press("Enter")
            page.wait_for_function(CHANGED, arg=[LMI_ROW, at_start], timeout=180_000)
            shown = page.evaluate(FIND_ROW, LMI_ROW)
        finally:
            browser.close()
    assert shown == expected, (shown, expected)
    assert not errors, errors
