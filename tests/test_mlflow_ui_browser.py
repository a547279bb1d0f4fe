"""What a researcher sees in the MLflow UI after a sweep, checked in headless Chromium (Debian's ``chromium``
driven by ``playwright``) against a real ``mlflow server`` on 127.0.0.1: the sweep's children under distinct
names, their SR values once the columns are chosen, the episode set in the Dataset column, the shared view
that opens with SR / SPL / SoftSPL shown, and the parent's bar chart; and the obvious comparison of two presets
(``-m experiment=baseline,sgimaginenav``): one experiment, one parent with its report, children named by the
preset alone, whose SR / SPL / SoftSPL show without a click in the sweep's own view, whose chart view opens on SR. Screenshots go to the test's temporary
folder (printed with ``pytest -s``)."""

from __future__ import annotations

import importlib.util
import json
import shutil

import pytest

from tests.conftest import run_sgnav
from tests.mlflow_server import mlflow_server

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_ARGS = ["--no-sandbox", "--headless", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
UI_TIMEOUT = 60_000  # [ms] the first page load compiles nothing but fetches a large bundle
RUN_NAME_CELL = "[role=gridcell][col-id='attributes.`Run Name`']"

pytestmark = [
    pytest.mark.skipif(CHROMIUM is None, reason="no chromium browser installed (apt-get install chromium)"),
    pytest.mark.skipif(importlib.util.find_spec("playwright") is None,
                       reason="playwright not installed (pip install -c constraints.txt -e '.[browser]')"),
]


@pytest.fixture(scope="module")
def sweep_store(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("ui_sweep")
    uri = f"sqlite:///{workdir}/store/mlflow.db"
    swept = run_sgnav(["-m", "env=toy_line", "agent=toy_walker", "tracking=mlflow", f"tracking.uri={uri}",
                       "agent.overshoot=0,1", "env.num_episodes=2", "name=uicheck"], workdir, timeout=600)
    assert swept.returncode == 0, swept.stderr[-3000:]
    parent = json.loads((workdir / "runs/uicheck/multirun/mlflow_parent.json").read_text())
    return workdir, uri, parent


def test_the_sweep_reads_in_the_mlflow_ui(sweep_store, tmp_path):
    import mlflow
    from playwright.sync_api import sync_playwright

    workdir, uri, parent = sweep_store
    mlflow.set_tracking_uri(uri)
    child_runs = mlflow.search_runs([parent["experiment_id"]], f"tags.mlflow.parentRunId = '{parent['run_id']}'")
    digests = {mlflow.get_run(r).inputs.dataset_inputs[0].dataset.digest for r in child_runs["run_id"]}
    shots = tmp_path / "screenshots"
    shots.mkdir()
    print(f"screenshots: {shots}")
    experiment = parent["experiment_id"]
    with mlflow_server(uri, workdir / "server_artifacts", tmp_path / "server.log") as url, \
            sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 2400, "height": 1000})  # wide: the grid renders visible columns
        page.set_default_timeout(UI_TIMEOUT)

        page.goto(f"{url}/#/experiments/{experiment}/runs?workflowType=machine_learning")
        parent_cell = page.locator(RUN_NAME_CELL, has_text="uicheck sweep")
        parent_cell.wait_for()
        parent_cell.locator("button").first.click()  # expand the sweep
        page.locator(RUN_NAME_CELL).nth(2).wait_for()  # the parent and both children (named 0 and 1) listed
        page.get_by_test_id("column-selection-dropdown").filter(has_text="Columns").click()
        picker = page.get_by_role("dialog")
        metric_names = picker.locator(".du-bois-light-tree-title").all_inner_texts()
        metrics_at = metric_names.index(next(n for n in metric_names if n.startswith("Metrics")))
        assert metric_names[metrics_at + 1 : metrics_at + 4] == ["SPL", "SR", "SoftSPL"]  # the headline first
        for name in ("SR", "SPL", "SoftSPL"):
            picker.get_by_text(name, exact=True).click()
        page.keyboard.press("Escape")
        page.locator("[role=gridcell][col-id='metrics.`SR`']").nth(2).wait_for()
        page.screenshot(path=shots / "runs_table.png")
        names = [text.split("\n")[-1] for text in page.locator(RUN_NAME_CELL).all_inner_texts()]
        sr = page.locator("[role=gridcell][col-id='metrics.`SR`']").all_inner_texts()
        datasets = page.locator("[role=gridcell][col-id='attributes.`Dataset`']").all_inner_texts()
        seen = dict(zip(names, zip(sr, datasets)))
        print(f"runs table: {seen}")
        assert set(names) == {"uicheck sweep", "0", "1"}  # the one swept value alone
        assert seen["0"][0] == "1" and seen["1"][0] == "0"
        assert {seen[n][1].split("\n")[0] for n in ("0", "1")} == {
            f"toy_line ({digest})" for digest in digests}

        page.goto(f"{url}/#/experiments/{experiment}/runs?viewStateShareKey=sgnav&workflowType=machine_learning")
        page.locator("[role=columnheader][col-id='metrics.`SoftSPL`']").wait_for()  # no picking needed
        page.screenshot(path=shots / "shared_view.png")

        page.goto(f"{url}/#/experiments/{experiment}/runs/{parent['run_id']}/artifacts?workflowType=machine_learning")
        page.get_by_text("report", exact=True).first.click()
        page.get_by_text("bars.png", exact=True).first.click()
        chart = page.locator("img[src^='blob:']").first
        chart.wait_for()
        page.wait_for_function("img => img.complete && img.naturalWidth > 0", arg=chart.element_handle())
        page.screenshot(path=shots / "parent_chart.png")
        assert page.get_by_text("report/bars.png").count() >= 1
        browser.close()


@pytest.fixture(scope="module")
def compare_store(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("ui_compare")
    uri = f"sqlite:///{workdir}/store/mlflow.db"
    swept = run_sgnav(["-m", "experiment=baseline,sgimaginenav", "episodes.limit=2", "artifact_episodes=0",
                       f"tracking.uri={uri}"], workdir, timeout=900)
    assert swept.returncode == 0, swept.stderr[-3000:]
    parent = json.loads((workdir / "runs/baseline-vs-sgimaginenav/multirun/mlflow_parent.json").read_text())
    return workdir, uri, parent


def test_two_presets_compare_in_one_experiment(compare_store, tmp_path):
    import mlflow
    from playwright.sync_api import sync_playwright

    workdir, uri, parent = compare_store
    client = mlflow.MlflowClient(tracking_uri=uri)
    experiments = [e for e in client.search_experiments() if e.name != "Default"]
    assert [e.name for e in experiments] == ["baseline-vs-sgimaginenav"]  # one experiment, named from the sweep
    runs = client.search_runs([experiments[0].experiment_id])
    parents = [r for r in runs if r.data.tags.get("sgnav.role") == "sweep"]
    children = [r for r in runs if r.data.tags.get("sgnav.role") == "job"]
    assert [p.info.run_id for p in parents] == [parent["run_id"]]
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parent["run_id"]}
    assert sorted(c.info.run_name for c in children) == ["baseline", "sgimaginenav"]
    assert {a.path for a in client.list_artifacts(parent["run_id"], "report")} >= {"report/report.md", "report/bars.png"}
    tags = parents[0].data.tags
    assert tags["sgnav.overrides"].startswith("experiment=baseline,sgimaginenav")  # the sweep's own overrides
    assert "sgnav.fusion" not in tags and tags["sgnav.env"] == "proc_house"  # only what the children share
    assert parents[0].info.end_time >= max(c.info.end_time for c in children)  # the sweep's duration
    report = (workdir / "runs/baseline-vs-sgimaginenav/multirun/report/report.md").read_text()
    assert "| experiment=baseline | 1 | 2 |" in report and "| experiment=sgimaginenav | 1 | 2 |" in report
    shots = tmp_path / "screenshots"
    shots.mkdir()
    print(f"screenshots: {shots}")
    view = f"{parent['experiment_id']}/runs?viewStateShareKey={parent['view']}&workflowType=machine_learning"
    with mlflow_server(uri, workdir / "server_artifacts", tmp_path / "server.log") as url, \
            sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1600, "height": 1000})  # the width of the report
        page.set_default_timeout(UI_TIMEOUT)

        page.goto(f"{url}/#/experiments/{view}")
        page.locator(RUN_NAME_CELL, has_text="sgimaginenav").first.wait_for()
        page.locator("[role=gridcell][col-id='metrics.`SoftSPL`']").nth(1).wait_for()
        page.screenshot(path=shots / "compare_table.png")
        names = [text.split("\n")[-1] for text in page.locator(RUN_NAME_CELL).all_inner_texts()]
        assert sorted(names) == ["baseline", "sgimaginenav"]  # no parent to expand: the children, by preset
        for metric in ("SR", "SPL", "SoftSPL"):  # shown, on screen, without a click
            header = page.locator(f"[role=columnheader][col-id='metrics.`{metric}`']")
            seen = header.evaluate("el => { const r = el.getBoundingClientRect();"
                                   " return el.contains(document.elementFromPoint(r.x + r.width / 2, r.y + 8)); }")
            assert seen, f"{metric} is off screen or covered"
        by_run = dict(zip(names, page.locator("[role=gridcell][col-id='metrics.`SR`']").all_inner_texts()))
        print(f"compare table: {by_run}")
        expected = {c.info.run_name: c.data.metrics["SR"] for c in children}
        assert {name: float(value) for name, value in by_run.items()} == expected

        page.goto(f"{url}/#/experiments/{view}&compareRunsMode=CHART")
        cards = page.get_by_test_id("experiment-view-compare-runs-card")
        cards.nth(2).wait_for()
        titles = [text.split("\n")[0].strip() for text in cards.all_inner_texts()]
        print(f"chart titles: {titles}")
        assert titles[:3] == ["SR", "SPL", "SoftSPL"]  # the headline first, then the other charts
        page.wait_for_timeout(1000)
        page.screenshot(path=shots / "compare_charts.png")
        legend = cards.first.inner_text()
        assert "baseline" in legend and "sgimaginenav" in legend and "sweep" not in legend  # no parent
        browser.close()
