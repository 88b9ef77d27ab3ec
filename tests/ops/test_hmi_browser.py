"""The HMI in a real browser: headless Chromium (Debian's package, driven by Playwright) on a live daemon
whose scenario person walks through the left field; the zone colour, the fraction against the
scan's (read over RTDE with ur_rtde), Reset with the operator token on a latched fault."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.conftest import CONFIGS, ROOT, poll
from tests.ops.support import HMI_WALK, PATIENT, free_port, journal

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no chromium on PATH: apt-get install chromium (.ci/run does) to run the browser test",
)
playwright_sync = pytest.importorskip(
    "playwright.sync_api", reason="playwright not installed (the test extra)"
)
rtde_receive = pytest.importorskip("rtde_receive")

DANGER_RGB = "rgb(198, 40, 40)"  # --danger of the page
NORMAL_RGB = "rgb(46, 125, 50)"


def _launch(p, profile: Path):  # type: ignore[no-untyped-def]
    """Headless Chromium with a fresh profile (``--user-data-dir``, which Playwright passes itself)."""
    return p.chromium.launch_persistent_context(
        str(profile),
        executable_path=CHROMIUM,
        headless=True,
        args=[
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
        ],
    )


def test_the_hmi_shows_the_walk_and_resets_a_latched_fault_in_chromium(tmp_path: Path) -> None:
    from tests.conftest import DaemonProcess, free_loopback_host, wait_for_port

    host = free_loopback_host()
    port = free_port(host)
    token_file = tmp_path / "operator.token"
    token_file.write_text("s3cret-operator-token\n", encoding="utf-8")
    token_file.chmod(0o600)
    receive = None
    daemon = None
    with playwright_sync.sync_playwright() as p:
        # the browser first: its start-up (seconds on a loaded machine) is not the scenario's time
        browser = _launch(p, tmp_path / "chromium-profile")
        try:
            daemon = DaemonProcess(
                tmp_path,
                str(CONFIGS / "cell.yaml"),
                "--scenario", HMI_WALK, *PATIENT,
                "--hmi", f"{host}:{port}",
                "--hmi-control",
                "--operator-token", str(token_file),
                host=host,
            )  # fmt: skip
            wait_for_port(host, port)
            receive = rtde_receive.RTDEReceiveInterface(host, -1.0, [], False, True)
            page = browser.new_page()
            page.set_viewport_size({"width": 1400, "height": 1000})
            page.goto(f"http://{host}:{port}/")

            def scan() -> int:
                return int(page.get_attribute("body", "data-scan") or -1)

            poll(lambda: scan() > 0, 10.0, 0.05, "the page showing a scan")
            # alive: data-scan changes at the WebSocket's rate (20 Hz; at least 5 changes in 1 s here)
            changes = page.evaluate(
                """() => new Promise((done) => { let n = 0;
                     const o = new MutationObserver(() => n++);
                     o.observe(document.body, { attributes: true, attributeFilter: ["data-scan"] });
                     setTimeout(() => { o.disconnect(); done(n); }, 1000); })"""
            )
            assert changes >= 5, f"data-scan changed {changes} times in 1 s"

            zone_left = page.locator("#zone-left")
            shown = "e => [e.dataset.zone, getComputedStyle(e).backgroundColor]"
            poll(lambda: zone_left.evaluate(shown) == ["danger", DANGER_RGB], 25.0, 0.02, "left quadrant red")
            # the fraction shown is the scan's (RTDE's speed_scaling is the published image's fraction)
            poll(
                lambda: page.locator("#fraction").inner_text() == f"{receive.getSpeedScaling():.3f}",
                3.0, 0.02, "the fraction shown equal to the scan's",
            )  # fmt: skip
            assert float(page.get_attribute("#fraction", "data-value") or "nan") == pytest.approx(
                receive.getOutputDoubleRegister(36), abs=1e-9
            )
            page.screenshot(path=str(tmp_path / "danger.png"))
            poll(
                lambda: zone_left.evaluate(shown) == ["normal", NORMAL_RGB], 20.0, 0.02, "left quadrant green"
            )

            faults = page.locator("#faults")
            poll(lambda: "estop" in faults.inner_text(), 20.0, 0.05, "the e-stop fault latched on the page")
            assert "emergency stop" in faults.inner_text()
            assert page.locator("#mode").inner_text() != "NORMAL"
            (ROOT / "out").mkdir(exist_ok=True)
            page.screenshot(path=str(ROOT / "out" / "hmi.png"), full_page=True)
            # the e-stop is released at 17.5 s; a wrong token is refused, the right one resets
            page.fill("#token", "wrong")
            page.click("#reset")
            poll(lambda: page.get_attribute("#command-result", "data-status") == "403", 5.0, 0.02, "refusal")
            assert "estop" in faults.inner_text()
            poll(
                lambda: float(page.locator("#t").inner_text().split()[0]) > 17.8,
                10.0,
                0.05,
                "e-stop released",
            )
            page.fill("#token", "s3cret-operator-token")
            page.click("#reset")
            poll(lambda: page.get_attribute("#command-result", "data-status") == "200", 5.0, 0.02, "accepted")
            poll(lambda: faults.inner_text().strip().startswith("none"), 5.0, 0.02, "the fault cleared")
            poll(
                lambda: page.locator("#mode").inner_text() == "NORMAL",
                5.0,
                0.02,
                "safety mode back to NORMAL",
            )
        finally:
            browser.close()
            if receive is not None:
                receive.disconnect()
            if daemon is not None:
                code, out, err = daemon.stop()
    assert daemon is not None
    assert code == 0, err[-2000:]
    lines = journal(daemon.journal)
    commands = [e for e in lines if e["event"] == "command"]
    assert {"name": "reset", "source": "hmi"} in [{k: e[k] for k in ("name", "source")} for e in commands]
    assert any(
        e["event"] == "transition" and e["what"] == "fault:estop" and e["new"] == "clear" for e in lines
    )
    assert f"HMI: http://{host}:{port}/" in out and f"HMI operator token: {token_file}" in out
