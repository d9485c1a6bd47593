"""The HTML report: self-contained, both tables beside the paper's, every figure, parameters with
sources, calibration and metadata; and it renders in a real headless browser with every image loaded.

The reproduce job runs once over NYCC (598 s) instead of paper-combined to keep this quick.
"""
import html
import html.parser
import json
import os
import shutil
import subprocess
import pytest

import isasim
import isasim.reproduce as rep
from isasim.cli import main
from isasim.io import jsonable
from isasim.plots.sets import CAPTIONS, REPRODUCE_STEMS
from isasim.report import CALIBRATION_STATEMENT, parameter_rows

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome")


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rep, "CYCLE", "nycc")
        report = rep.reproduce(out, False, log=lambda text: None)
    return out, report


@pytest.fixture(scope="module")
def page(job):
    out, report = job
    return (out / "report.html").read_text(encoding="utf-8")


class Collector(html.parser.HTMLParser):
    """Every tag with its attributes, and the text."""

    def __init__(self):
        super().__init__()
        self.tags, self.text = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


def parse(text):
    c = Collector()
    c.feed(text)
    return c


# ------------------------------------------------------------------ the files
def test_outputs_written(job):
    out, report = job
    assert report["report_html"] == "report.html"
    for name in rep.output_names():
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert set(report["figures"]) == set(REPRODUCE_STEMS)
    assert report["figures"]["fig09_speed"] == ["figures/fig09_speed.png", "figures/fig09_speed.svg"]
    assert json.loads((out / "summary.json").read_text()) == report
    assert not [p for p in out.rglob(".*")]                         # no temporary files left


def test_table3_runs_saved_whole_and_summarised_before_their_series_are_dropped(job, monkeypatch):
    """Each run is written and summarised as soon as it is done; only the figures' runs keep their
    series in memory (issue 12: peak RSS).  The saved files are whole, and summary.json's runs
    are the saved runs' summaries."""
    out, report = job
    for key, _, _ in rep.RUNS:
        saved = isasim.Result.load(out / rep.RUNS_DIR / key)
        assert len(saved.series["time_s"]) > 100, key
        volatile = ("wall_time_s", "load_time_s", "kernel_load")
        assert {k: v for k, v in jsonable(saved.summary()).items() if k not in volatile} == \
            {k: v for k, v in report["runs"][key].items() if k not in volatile}, key
    monkeypatch.setattr(rep, "CYCLE", "nycc")
    kept = {}
    rep.simulate_runs(log=lambda text: None, on_result=lambda key, r: kept.setdefault(key, r))
    assert list(kept) == [key for key, _, _ in rep.RUNS] and all(len(r.series["time_s"]) for r in kept.values())


def test_self_contained(page):
    doc = parse(page)
    lowered = page.lower()
    assert "@import" not in lowered and "url(" not in lowered          # no CSS fetches
    for tag, attrs in doc.tags:
        for key in ("src", "href", "srcset", "data", "poster", "action"):
            value = (attrs.get(key) or "").strip().lower()
            assert not value.startswith(("http://", "https://", "//", "ftp://")), (tag, key, value[:80])
            if key == "href" and value:
                assert value.startswith("#"), (tag, value[:80])          # only in-page links
        assert tag not in ("script", "link", "iframe", "object", "embed"), tag
    imgs = [attrs for tag, attrs in doc.tags if tag == "img"]
    assert len(imgs) == len(REPRODUCE_STEMS)
    for attrs in imgs:
        assert attrs["src"].startswith("data:image/png;base64,")
    assert "http://" not in page and "https://" not in page


def test_tables_beside_the_paper(page, job):
    _, report = job
    text = " ".join(parse(page).text)
    for number in ("3.143", "9.54", "3.025", "9.95", "4.29 %", "48 %", "17 %", "35 %"):   # the paper's
        assert number in text, number
    t2, t3 = report["table2"], report["table3"]
    for number in (f"{t2['conventional']['fuel_kg']:.3f}", f"{t2['isa']['fuel_kg']:.3f}",
                   f"{t2['conventional']['mpg']:.2f}", f"{t2['isa']['mpg']:.2f}", f"{t2['improvement_pct']:.2f} %",
                   f"{t3['shutoff_pct']:.0f} %", f"{t3['regen_pct']:.0f} %", f"{t3['load_point_pct']:.0f} %"):
        assert number in text, number
    assert "Table 2" in text and "Table 3" in text
    # the tables are the ones `isasim reproduce` prints
    for row in rep.table2_rows(report) + rep.table3_rows(report):
        assert row[0] in text


def test_figures_captions_parameters_calibration_metadata(page, job):
    out, report = job
    doc = parse(page)
    text = " ".join(doc.text)
    figure_ids = [attrs.get("id") for tag, attrs in doc.tags if tag == "figure"]
    assert figure_ids == list(REPRODUCE_STEMS)
    for stem in REPRODUCE_STEMS:
        assert CAPTIONS[stem] in text
    for n in ("Fig. 1", "Figs. 3 and 4", "Fig. 9", "Fig. 10", "Fig. 11", "Fig. 12", "Fig. 13", "Fig. 14", "Fig. 15"):
        assert n in text, n
    # parameters: key, value, source from the packaged TOML comments
    conv = isasim.load_vehicle("hmmwv")
    rows, _ = parameter_rows(conv)
    mass = [r for r in rows if r[:2] == ("body", "test_mass_kg")][0]
    assert mass[3] == f"{conv.values['body']['test_mass_kg']:g}" and mass[4].startswith("[cal]")
    assert "test_mass_kg" in text and mass[4] in text
    assert "[paper] 10 kW permanent-magnet machine" in text             # a hybrid key and its source
    assert "package:engine_advisor_ci119_fuel_map.csv" in text          # a table shown by its file
    # calibration statement and metadata
    assert CALIBRATION_STATEMENT.split("{")[0].strip()[:60] in text
    assert f"{conv.values['body']['test_mass_kg']:g} kg" in text
    assert isasim.__version__ in text and "nycc" in text and "time step" in text
    for key in ("conventional", "isa", "no_shutoff", "no_regen", "no_load_point", "isa_functions_off",
                "belt_alternator"):
        assert f"run {key}" in text
    assert "wall time" in text


def test_fig15_caption_says_how_the_hybrids_charge_was_balanced_from_its_run(page, job):
    """Fig. 15's caption quotes the hybrid run's own SOC and fuel: no "charge-balanced (final SOC =
    initial SOC)" for a run whose SOC moved, and the correction that makes Table 2's fuel differ
    from what the run burned."""
    _, report = job
    isa = report["runs"]["isa"]
    doc = parse(page)
    start = page.index('<figure id="fig15_fuel_soc">')
    caption = html.unescape(page[page.index("<figcaption>", start) + 12:page.index("</figcaption>", start)])
    s0, s1 = isa["soc_initial"], isa["soc_final"]
    assert f"its SOC goes from {s0:.3f} to {s1:.3f}" in caption
    assert "final SOC = initial SOC" not in caption
    if abs(s1 - s0) > 0.005:
        assert "does not end at the SOC it started at" in caption and "charge-balanced" not in caption
    if "fuel_kg_uncorrected" in isa:
        burned, fuel = isa["fuel_kg_uncorrected"], isa["fuel_kg"]
        assert (f"corrected by {fuel - burned:+.3f} kg to zero battery energy change (SAE J1711-style), from the "
                f"{burned:.3f} kg the run burned to {fuel:.3f} kg, the figure Table 2 quotes") in caption
        assert f"{report['table2']['isa']['fuel_kg']:.3f}" in caption
    assert doc.text                                                   # (parsed)


def test_nothing_overwritten_without_force(job, tmp_path, monkeypatch):
    """Existing report or figure files stop the job before any simulation."""
    def no_sim(*args, **kwargs):
        raise AssertionError("simulated although an output exists")
    monkeypatch.setattr(rep, "simulate", no_sim)
    monkeypatch.setattr(rep, "search_balanced", no_sim)
    for name in ("report.html", "figures/fig09_speed.svg"):
        d = tmp_path / name.replace("/", "_")
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        (d / name).write_text("keep")
        with pytest.raises(isasim.InputError, match="already exists"):
            rep.reproduce(d, False, log=lambda text: None)
        assert (d / name).read_text() == "keep"
        assert not (d / "summary.json").exists()


def test_cli_reproduce_refuses_existing_report(job, capsys):
    out, _ = job
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    assert main(["reproduce", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == mtimes


def test_saved_job_reads_back_and_plots(job, capsys):
    """The job's directory reads back into Results equal to the runs, and `isasim plot` redraws it."""
    out, report = job
    kind, results, saved_report = rep.load_saved(out)
    assert kind == "reproduce" and saved_report == report
    assert set(results) == {key for key, _, _ in rep.RUNS}
    for key, result in results.items():
        assert jsonable(result.summary()) == report["runs"][key], key
    assert results["isa"].meta["reproduce_wall_time_s"] > 0
    before = (out / "figures" / "fig09_speed.png").stat().st_mtime_ns
    assert main(["plot", str(out), "--force"]) == 0
    assert f"{len(REPRODUCE_STEMS)} figures" in capsys.readouterr().err
    assert (out / "figures" / "fig09_speed.png").stat().st_mtime_ns >= before


def test_plot_rewrites_the_figure_list_of_summary_json(job, tmp_path, capsys):
    """After `isasim plot` on a reproduce directory, summary.json's `figures` names exactly the files in
    figures/ and `report_html` the refreshed report; every other key is as the job wrote it."""
    out = tmp_path / "job"
    shutil.copytree(job[0], out)
    before = json.loads((out / "summary.json").read_text())
    stale = dict(before, figures={**before["figures"], "fig99_gone": ["figures/fig99_gone.png"]}, report_html=None)
    (out / "summary.json").write_text(json.dumps(stale))
    assert main(["plot", str(out), "--force"]) == 0
    assert "figure list of" in capsys.readouterr().err
    after = json.loads((out / "summary.json").read_text())
    listed = sorted(name for files in after["figures"].values() for name in files)
    assert listed == sorted(f"figures/{p.name}" for p in (out / "figures").iterdir())
    assert set(after["figures"]) == set(before["figures"]) and "fig99_gone" not in after["figures"]
    assert after["report_html"] == "report.html" and (out / after["report_html"]).is_file()
    assert after["figures_wall_time_s"] > 0
    keep = lambda d: {k: v for k, v in d.items() if k not in ("figures", "report_html", "figures_wall_time_s")}
    assert keep(after) == keep(before)
    assert sorted(os.listdir(out)) == ["figures", "report.html", "runs", "summary.json"]     # no staging left


def test_plot_adds_the_figures_to_a_job_written_without_them(tmp_path, capsys, monkeypatch):
    """reproduce(figures=False) lists none; a first `isasim plot` needs no --force and lists what it drew."""
    monkeypatch.setattr(rep, "CYCLE", "nycc")
    out = tmp_path / "job"
    rep.reproduce(out, figures=False, log=lambda text: None)
    assert json.loads((out / "summary.json").read_text())["figures"] == {}
    assert main(["plot", str(out)]) == 0
    after = json.loads((out / "summary.json").read_text())
    assert set(after["figures"]) == set(REPRODUCE_STEMS) & set(after["figures"]) and after["figures"]
    assert all((out / name).is_file() for files in after["figures"].values() for name in files)
    assert after["report_html"] == "report.html"


# ------------------------------------------------------------------ a real browser
def find_chromium():
    for name in CHROMIUM_CANDIDATES:
        path = shutil.which(name) or (name if os.path.isfile(name) and os.access(name, os.X_OK) else None)
        if path:
            return path
    return None


CHECK_SCRIPT = """<script>
window.__isasim_errors = [];
window.addEventListener('error', function (e) {
  window.__isasim_errors.push(e.message || ('failed to load ' + (e.target && e.target.tagName)));
}, true);
window.addEventListener('unhandledrejection', function (e) { window.__isasim_errors.push('rejection ' + e.reason); });
['error', 'warn'].forEach(function (level) {
  var orig = console[level];
  console[level] = function () {
    window.__isasim_errors.push(level + ': ' + Array.prototype.join.call(arguments, ' '));
    orig.apply(console, arguments);
  };
});
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  var out = document.createElement('pre');
  out.id = 'isasim-check';
  out.textContent = JSON.stringify({total: imgs.length, loaded: ok.length,
                                    widths: ok.map(function (i) { return i.naturalWidth; }),
                                    errors: window.__isasim_errors,
                                    title: document.title});
  document.body.appendChild(out);
});
</script>"""


def browser_check(page, tmp_path):
    """Load ``page`` in headless Chromium with the probe: its result dict and the page's console lines."""
    exe = find_chromium()
    if exe is None:
        pytest.skip("chromium not found (CI installs it: .ci/run)")
    assert page.count("<head>") == 1
    checked = tmp_path / "report_checked.html"                     # the report plus the probe, first in <head>
    checked.write_text(page.replace("<head>", "<head>" + CHECK_SCRIPT, 1), encoding="utf-8")
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-extensions", "--disable-default-apps", f"--user-data-dir={tmp_path / 'profile'}",
           "--enable-logging=stderr", "--v=0", "--virtual-time-budget=15000", "--dump-dom", checked.as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    start = proc.stdout.find('<pre id="isasim-check">')
    assert start >= 0, "the page's load event never ran\n" + proc.stderr[-3000:]
    end = proc.stdout.find("</pre>", start)
    raw = proc.stdout[start + len('<pre id="isasim-check">'):end]
    # the browser's own log: no console message from the page at all (the report has no scripts)
    console = [line for line in proc.stderr.splitlines() if "CONSOLE" in line and checked.name in line]
    return json.loads(html.unescape(raw)), console


def test_renders_in_headless_chromium(job, tmp_path):
    out, _ = job
    result, console = browser_check((out / "report.html").read_text(encoding="utf-8"), tmp_path)
    assert result["total"] == len(REPRODUCE_STEMS)
    assert result["loaded"] == result["total"], result
    assert all(w > 300 for w in result["widths"])
    assert result["errors"] == [], result["errors"]
    assert "isasim" in result["title"]
    assert console == [], console


@pytest.fixture(scope="module")
def optimal_page(job, tmp_path_factory):
    """The report with the section of ``isasim reproduce --optimal``, built from the job's saved runs as
    reproduce(optimal=True) builds it (reproduce_section, then the figures and the page)."""
    from isasim.optimal.compare import reproduce_section
    out, report = job
    _, results, _ = rep.load_saved(out)
    full = {**report, "optimal": jsonable(reproduce_section(results, isasim.load_cycle("nycc")))}
    where = tmp_path_factory.mktemp("optimal")
    drawn = rep._draw(where, full, results, log=lambda text: None)
    return (where / drawn["report_html"]).read_text(encoding="utf-8"), full, drawn


def test_optimal_section(optimal_page, tmp_path):
    page, full, drawn = optimal_page
    opt = full["optimal"]
    assert "fig_optimal_soc_isa" in drawn["figures"]
    assert '<h2 id="optimal">' in page and 'href="#optimal"' in page and 'id="fig_optimal_soc_isa"' in page
    assert f"{opt['dp']['fuel_kg']:.4f}" in page and f"{opt['paper']['captured_pct']:.0f}" in page
    assert opt["dp"]["soc_final"] >= opt["dp"]["soc_initial"] - 1e-9
    grid = opt["dp"]["grid"]            # the grid as solved: the default pack's DP has a polarization voltage too
    assert grid["vp_points"] > 1 and (f"{grid['soc_points']} SOC points x {grid['vp_points']} polarization-voltage "
                                      f"points x {grid['levels']} ISA torque levels") in page
    # the figure's caption does not call the paper's run charge-balanced: its SOC (drawn) moved
    assert abs(opt["paper"]["soc_final"] - opt["paper"]["soc_initial"]) > 0.005
    start = page.index('<figure id="fig_optimal_soc_isa">')
    caption = html.unescape(page[page.index("<figcaption>", start):page.index("</figcaption>", start)])
    assert "charge-balanced forward" not in caption and "its SOC as run" in caption
    assert opt["dp"]["fuel_kg"] < opt["conventional"]["fuel_kg_quasi_static"]        # something was saved
    assert len(opt["trajectory"]["soc"]) == len(opt["trajectory"]["isa_torque_Nm"]) + 1
    result, console = browser_check(page, tmp_path)
    assert result["total"] == len(REPRODUCE_STEMS) + 1 and result["loaded"] == result["total"], result
    assert result["errors"] == [] and console == []

