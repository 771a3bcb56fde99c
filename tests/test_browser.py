"""Every lesson in a real browser: JupyterLab runs it in headless Chromium (playwright), then
the test checks that no cell failed, that every explorer renders as widgets (no "Loading
widget...", no text fallback such as `IntSlider(value=...)`), that progress bars render as
widgets, and that one interaction with each explorer redraws its figure.

Needs Debian's `chromium` on PATH and the `playwright` package; never runs `playwright
install`. Without them the tests skip, unless TVAD_BROWSER=required (the CI), where they
fail. Select or deselect them with `-m browser` / `-m "not browser"`.

The lessons run from copies in a temporary folder (JupyterLab's autosave writes outputs into
the notebooks it runs). Models come from $TVAD_CACHE: the ones the recipes define are trained
first where the cache lacks them, outside the lessons' deadlines, and the nbval runs of the
notebooks that follow reuse them.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import nbformat
import pytest

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parent.parent
LESSONS = sorted((REPO / "notebooks").glob("*.ipynb"))
LESSON_DEADLINE_S = 300        # a lesson takes 10-60 s with cached models
REDRAW_TIMEOUT_S = 90          # an explorer's redraw takes 0.1-5 s
SERVER_START_S = 90
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update"]
STDERR = "application/vnd.jupyter.stderr"
# where lessons create explorers: `widgets.aliasing_explorer(env)` and the like
EXPLORER_CALL = re.compile(r"(?<!def )\b\w+_explorer\s*\(")
# an error rendered in an output area (a cell's, or an Output widget's inside an explorer)
TRACEBACK = re.compile(r"Traceback \(most recent call last\)|^\s*[\w.]*(Error|Exception)\b", re.M)
# the plain-text repr of a progress bar drawn as text (tqdm without its notebook widget)
TQDM_TEXT = re.compile(r"\d+/\d+ \[\d+:\d+<|\d+(\.\d+)?(it/s|s/it)\]")
# a Markdown table printed as text, not rendered: its rule line `|---|---|`
MARKDOWN_TABLE = re.compile(r"^\s*\|(\s*:?-{3,}:?\s*\|)+\s*$", re.M)
MARKDOWN = "text/markdown"


def widget_class_names() -> list[str]:
    """The names of ipywidgets' widget classes: their repr, `IntSlider(value=3)`, is what a
    notebook shows where the widget does not render."""
    import ipywidgets
    return sorted(name for name, value in vars(ipywidgets).items()
                  if isinstance(value, type) and issubclass(value, ipywidgets.DOMWidget))


# `IntSlider(value=3)`, `VBox(children=(...))`, `Output()`; and a figure shown as text
FALLBACK = re.compile(r"(?<![\w.])(?:%s)\((?:\)|[a-z_]+=)|<Figure size \d+x\d+ with" % "|".join(widget_class_names()))


def unavailable(reason: str):
    """Skip, or fail where the CI demands the browser test (TVAD_BROWSER=required)."""
    if os.environ.get("TVAD_BROWSER", "").lower() == "required":
        pytest.fail(f"{reason} (TVAD_BROWSER=required)", pytrace=False)
    pytest.skip(reason)


# --- the models ---------------------------------------------------------------------------

# a lesson's `pretrained("name", ...)` or `pretrained(f"rod_{sensor}", ...)`: the recipe names it loads
PRETRAINED_CALL = re.compile(r"""pretrained\((f?)["']([^"']+)["']""")


def lesson_recipes(names) -> list[str]:
    """The recipes among `names` that some lesson loads; a lesson's f-string field (`{sensor}`)
    stands for one lower-case word."""
    patterns = []
    for lesson in LESSONS:
        for cell in nbformat.read(lesson, as_version=4).cells:
            for fstring, name in PRETRAINED_CALL.findall(cell.source if cell.cell_type == "code" else ""):
                patterns.append(re.sub(r"\\\{[^}]*\\\}", "[a-z]+", re.escape(name)) if fstring else re.escape(name))
    return [name for name in names if any(re.fullmatch(pattern, name) for pattern in patterns)]


def test_lesson_recipes_are_what_the_lessons_load():
    from tvad_mini.recipes import RECIPES
    assert lesson_recipes(RECIPES) == ["moving_block", "moving_block_walls", "moving_block_full", "rod_bubbles",
                                       "rod_gelslim", "rod_collar_bubbles", "rod_collar_gelslim", "rod_collar_gelslim_free"]


@pytest.fixture(scope="module")
def cached_models():
    """The models the lessons load: shipped for the default seed 0; for another $TVAD_SEED (or
    with TVAD_TRAIN=1) those that $TVAD_CACHE lacks train first, on every core, outside the
    lessons' deadlines."""
    from tvad_mini.recipes import RECIPES, prepare_models
    start = time.perf_counter()
    trained = prepare_models(lesson_recipes(RECIPES), progress=False)
    if trained:
        print(f"\n[browser] trained {len(trained)} uncached model(s) in {time.perf_counter() - start:.0f} s: "
              + ", ".join(Path(path).name for path in trained))


# --- the browser --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    """Headless Debian chromium, driven by playwright."""
    executable = shutil.which("chromium")
    if executable is None:
        unavailable("no `chromium` on PATH (Debian: apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        unavailable("the playwright package is not installed (pip install -r environment.txt)")
    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        try:
            yield chromium
        finally:
            chromium.close()


# --- JupyterLab ---------------------------------------------------------------------------

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Lab:
    """A JupyterLab server on 127.0.0.1 serving `root`, with its own settings, workspaces,
    config and runtime folders under `home`."""

    def __init__(self, root: Path, home: Path):
        self.root, self.home, self.token = root, home, secrets.token_hex(16)
        self.process, self.port, self.log = None, None, home / "server.log"
        settings = home / "settings"
        # every cell stays in the page (no windowing), so every prompt and output can be read;
        # no news or update checks popping up over the notebook
        for plugin, values in {"notebook-extension/tracker": {"windowingMode": "none"},
                               "apputils-extension/notification": {"fetchNews": "false", "checkForUpdates": False}
                               }.items():
            path = settings / "@jupyterlab" / f"{plugin}.jupyterlab-settings"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(values))
        self.env = {**os.environ, "TVAD_THREADS": "1", "JUPYTER_CONFIG_DIR": str(home / "config"),
                    "JUPYTER_RUNTIME_DIR": str(home / "runtime"), "IPYTHONDIR": str(home / "ipython")}
        # the README's test command sets MPLBACKEND=Agg; a kernel that inherits it shows no figures
        self.env.pop("MPLBACKEND", None)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> None:
        for _ in range(3):          # another process may take the free port before the server does
            self.port = free_port()
            command = [sys.executable, "-m", "jupyter", "lab", "--no-browser", "--ip", "127.0.0.1",
                       "--port", str(self.port), "--ServerApp.port_retries=0", f"--ServerApp.token={self.token}",
                       "--LabApp.expose_app_in_browser=True", f"--ServerApp.root_dir={self.root}",
                       f"--LabApp.user_settings_dir={self.home / 'settings'}",
                       f"--LabApp.workspaces_dir={self.home / 'workspaces'}"]
            if os.geteuid() == 0:
                command.append("--allow-root")
            with open(self.log, "ab") as log:
                self.process = subprocess.Popen(command, cwd=self.root, env=self.env, stdout=log,
                                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                start_new_session=True)
            deadline = time.monotonic() + SERVER_START_S
            while time.monotonic() < deadline and self.process.poll() is None:
                with contextlib.suppress(OSError):
                    self.api("GET", "status")
                    return
                time.sleep(0.5)
            self.stop()
        raise RuntimeError(f"JupyterLab did not start; its log:\n{self.log.read_text()[-3000:]}")

    def api(self, method: str, path: str, timeout: float = 10):
        request = urllib.request.Request(f"{self.url}/api/{path}", method=method,
                                         headers={"Authorization": f"token {self.token}"})
        with urllib.request.urlopen(request, timeout=timeout) as response:
            body = response.read()
        return json.loads(body) if body else None

    def shutdown_kernel(self, path: str) -> None:
        """End the session (and kernel) of the notebook at `path` (relative to root)."""
        with contextlib.suppress(OSError, ValueError):
            for session in self.api("GET", "sessions"):
                if session.get("path") == path:
                    self.api("DELETE", f"sessions/{session['id']}")

    def stop(self) -> None:
        """Stop the server and every kernel it started, whatever state they are in."""
        if self.process is None:
            return
        if self.process.poll() is None:
            with contextlib.suppress(OSError, ValueError):
                self.api("POST", "shutdown")        # shuts down the kernels too
            try:
                self.process.wait(15)
            except subprocess.TimeoutExpired:
                pass
        for sig in (signal.SIGTERM, signal.SIGKILL):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.process.pid, sig)
            try:
                self.process.wait(5)
                break
            except subprocess.TimeoutExpired:
                continue
        # kernels run in their own sessions; any left are found by their connection file
        runtime = str(self.home / "runtime")
        for proc in Path("/proc").glob("[0-9]*"):
            with contextlib.suppress(OSError):
                if runtime in proc.joinpath("cmdline").read_bytes().decode(errors="replace"):
                    os.kill(int(proc.name), signal.SIGKILL)
        self.process = None


@pytest.fixture(scope="module")
def lab(browser, cached_models):
    """JupyterLab serving copies of the lessons (notebooks/ and what lies beside them) from a
    temporary folder, stopped and deleted at the end."""
    home = Path(tempfile.mkdtemp(prefix="tvad-browser-"))
    root = home / "root"
    shutil.copytree(REPO / "notebooks", root / "notebooks", ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    server = Lab(root, home)
    try:
        server.start()
        yield server
    finally:
        server.stop()
        shutil.rmtree(home, ignore_errors=True)


# --- running a notebook and reading its page ----------------------------------------------

KERNEL_READY = """() => {
  const panel = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  const kernel = panel && panel.sessionContext && panel.sessionContext.session && panel.sessionContext.session.kernel;
  return !!kernel && kernel.status === 'idle' && kernel.connectionStatus === 'connected';
}"""

# per code cell of the notebook model: its execution count and its errors ("ename: evalue")
CELL_ERRORS = """() => {
  const model = window.jupyterapp.shell.currentWidget.content.model, cells = [];
  for (let i = 0; i < model.cells.length; i++) {
    const cell = model.cells.get(i);
    if (cell.type !== 'code') continue;
    const errors = cell.outputs.toJSON().filter(o => o.output_type === 'error').map(o => `${o.ename}: ${o.evalue}`);
    cells.push({index: i, count: cell.executionCount, errors: errors});
  }
  return cells;
}"""

# every rendered output, including those inside explorers' Output widgets
OUTPUTS = """() => Array.from(document.querySelectorAll('.jp-Notebook .jp-OutputArea-output')).map(e => ({
  mime: e.getAttribute('data-mime-type'), text: e.innerText,
  cell: Array.from(document.querySelectorAll('.jp-Notebook .jp-Cell')).indexOf(e.closest('.jp-Cell'))}))"""

# mark each explorer: a cell output holding a widget box with controls and an Output widget
MARK_EXPLORERS = """() => {
  let n = 0;
  for (const out of document.querySelectorAll('.jp-Notebook .jp-Cell .jp-OutputArea-output')) {
    if (out.parentElement.closest('.widget-output')) continue;          // an output inside a widget
    const box = out.querySelector(':scope > .widget-box');
    if (box && box.querySelector('.widget-output') && box.querySelector('.widget-slider, .widget-toggle-buttons')) {
      box.setAttribute('data-explorer', String(n++));
    }
  }
  return n;
}"""


def open_and_run(page, lab: Lab, path: str, deadline_s: float) -> tuple[float, float]:
    """Open the notebook at `path`, run all its cells from the Run menu and wait until every
    code cell has an execution count, or until a cell failed and the run stopped. Returns the
    seconds until its kernel was ready and those the run took."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    opening = time.monotonic()
    name = re.sub(r"\W", "-", Path(path).stem)
    page.goto(f"{lab.url}/lab/workspaces/{name}/tree/{path}?reset&token={lab.token}")
    try:
        page.wait_for_selector(".jp-Notebook", timeout=60_000)
    except PlaywrightTimeout:
        raise AssertionError(f"JupyterLab did not show {path} within 60 s") from None
    try:
        page.wait_for_function(KERNEL_READY, timeout=60_000)
    except PlaywrightTimeout:
        raise AssertionError(f"the kernel of {path} was not ready within 60 s") from None
    opened = time.monotonic() - opening
    page.locator(".lm-MenuBar-itemLabel", has_text=re.compile(r"^Run$")).click()
    page.locator(".lm-Menu-itemLabel", has_text=re.compile(r"^Run All Cells$")).click()
    start = time.monotonic()
    while True:
        prompts = page.eval_on_selector_all(".jp-Notebook .jp-CodeCell .jp-InputArea-prompt",
                                            "els => els.map(e => e.textContent.trim())")
        running = [p for p in prompts if p in ("[*]:", "[ ]:", "")]
        if prompts and not running:
            break
        if "[*]:" not in prompts and any(c["errors"] for c in page.evaluate(CELL_ERRORS)):
            break                                       # a cell failed: Run All stops there
        if time.monotonic() - start > deadline_s:
            raise AssertionError(f"{path} did not finish in {deadline_s:.0f} s: prompts {prompts}")
        time.sleep(0.5)
    elapsed = time.monotonic() - start
    try:
        page.wait_for_function(KERNEL_READY, timeout=60_000)    # the last outputs are in
    except PlaywrightTimeout:
        raise AssertionError(f"the kernel of {path} stayed busy after its cells ran") from None
    return opened, elapsed


def problems(page) -> dict:
    """What is wrong with the page's outputs: errors, text fallbacks, widgets left loading."""
    cells = page.evaluate(CELL_ERRORS)
    outputs = page.evaluate(OUTPUTS)
    found = {
        "not run": [f"cell {c['index']}" for c in cells if c["count"] is None],
        "errors": [f"cell {c['index']}: {e}" for c in cells for e in c["errors"]],
        # also what the kernel's error outputs and explorers' callbacks show
        "tracebacks": [f"cell {o['cell']}: {o['text'][-400:]}" for o in outputs
                       if o["mime"] == STDERR and TRACEBACK.search(o["text"])],
        "text fallbacks": [f"cell {o['cell']}: {m.group(0)}" for o in outputs if o["mime"] is not None
                           for m in FALLBACK.finditer(o["text"])],
        "tqdm as text": [f"cell {o['cell']}: {o['text'][:120]!r}" for o in outputs
                         if o["mime"] is not None and TQDM_TEXT.search(o["text"])],
        "markdown as text": [f"cell {o['cell']}" for o in outputs
                             if o["mime"] not in (None, MARKDOWN) and MARKDOWN_TABLE.search(o["text"])],
        "loading widgets": [f"cell {o['cell']}" for o in outputs
                            if "Loading widget" in o["text"] or "Error displaying widget" in o["text"]],
    }
    return {key: value for key, value in found.items() if value}


def stderr_texts(page) -> list[str]:
    """The stderr outputs that are not errors (warnings and the like), for the report."""
    return [o["text"].strip() for o in page.evaluate(OUTPUTS)
            if o["mime"] == STDERR and not TRACEBACK.search(o["text"])]


PIXELS = """async (shown) => {
  const src = shown.src, img = new Image();           // the picture of one src, even if shown changes meanwhile
  img.src = src;
  await img.decode();
  const canvas = document.createElement('canvas');
  canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
  const context = canvas.getContext('2d');
  context.drawImage(img, 0, 0);
  const data = context.getImageData(0, 0, canvas.width, canvas.height).data;
  let transparent = 0, varied = false;
  for (let i = 0; i < data.length; i += 4) {
    if (data[i + 3] < 255) transparent++;
    if (data[i] !== data[0] || data[i + 1] !== data[1] || data[i + 2] !== data[2]) varied = true;
  }
  return {src, pixels: data.length / 4, transparent, varied};
}"""


def figure_of(explorer):
    """A hash of the figure the explorer's FigureView shows (None while there is none), read
    with its pixels; AssertionError when it is blank (one colour) or has transparent pixels."""
    images = explorer.locator("img.widget-image")
    if images.count() == 0 or not images.first.get_attribute("src"):
        return None
    pixels = images.first.evaluate(PIXELS)
    assert pixels["pixels"] > 0 and pixels["varied"], f"the figure is blank: {pixels['pixels']} pixels of one colour"
    assert pixels["transparent"] == 0, f"the figure has {pixels['transparent']} transparent pixel(s) of {pixels['pixels']}"
    return hashlib.sha256(pixels["src"].encode()).hexdigest()


def change_first_control(explorer, key: str | None = None) -> tuple[str, str | None]:
    """Change the explorer's first control that can change, once (a slider one step by keyboard,
    towards `key` where given, a toggle button not selected yet by a click); returns what was
    done and the key pressed."""
    controls = explorer.locator(".widget-slider, .widget-toggle-buttons")
    for i in range(controls.count()):
        control = controls.nth(i)
        if "widget-slider" in control.get_attribute("class").split():
            handle = control.locator(".noUi-handle").first
            low, high, value = (handle.get_attribute(f"aria-value{a}") for a in ("min", "max", "now"))
            if low == high:
                continue                                    # a slider with one value
            label = control.locator(".widget-label").inner_text()
            handle.scroll_into_view_if_needed()
            handle.focus()
            key = key or ("ArrowLeft" if value == high else "ArrowRight")
            handle.press(key)
            done = f"slider {label!r} {value} -> {handle.get_attribute('aria-valuenow')}"
            assert handle.get_attribute("aria-valuenow") != value, f"{done}: the slider did not move"
            return done, key
        buttons = control.locator("button:not(.mod-active):not([disabled])")
        if buttons.count():
            label = buttons.first.inner_text()
            buttons.first.scroll_into_view_if_needed()
            buttons.first.click()
            return f"toggle button {label!r}", None
    raise AssertionError(f"none of its {controls.count()} control(s) can change")


def interact(explorer, timeout_s: float) -> str:
    """Change the explorer's first control and wait for its figure to change. Where it has not
    changed after half of `timeout_s`, the control is changed once more (in one CI run of many
    a keyboard step in JupyterLab never reached the kernel) and the report says so. Returns
    what was done; AssertionError if the figure stays as it was."""
    before = figure_of(explorer)
    assert before is not None, "the explorer shows no figure"
    done, key = [], None
    for _ in range(2):
        what, key = change_first_control(explorer, key)
        done.append(what)
        deadline = time.monotonic() + timeout_s / 2
        while time.monotonic() < deadline:
            after = figure_of(explorer)
            if after is not None and after != before:
                return ", then ".join(done)
            time.sleep(0.25)
    said = " ".join(explorer.inner_text().split())[-300:]
    raise AssertionError(f"{', then '.join(done)}: the figure did not change within {timeout_s:.0f} s; "
                         f"the page's problems: {problems(explorer.page)}; the explorer's text: {said!r}")


def check_explorers(page, expected: int, timeout_s: float = REDRAW_TIMEOUT_S) -> list[str]:
    """Every explorer renders with controls and a figure, and one interaction redraws it."""
    found = page.evaluate(MARK_EXPLORERS)
    assert found == expected, f"{found} explorer(s) render as widgets, expected {expected}"
    done = []
    for i in range(found):
        explorer = page.locator(f'[data-explorer="{i}"]')
        try:
            done.append(interact(explorer, timeout_s))
        except AssertionError as error:
            raise AssertionError(f"explorer {i + 1} of {found}: {error}") from None
    page.wait_for_function(KERNEL_READY, timeout=60_000)
    return done


def explorer_calls(notebook: Path) -> int:
    nb = nbformat.read(notebook, as_version=4)
    return sum(len(EXPLORER_CALL.findall(cell.source)) for cell in nb.cells if cell.cell_type == "code")


@contextlib.contextmanager
def notebook_page(browser, lab: Lab, path: str):
    """A fresh page; the notebook's kernel is shut down afterwards."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    try:
        yield context.new_page()
    finally:
        context.close()
        lab.shutdown_kernel(path)


# --- the tests ----------------------------------------------------------------------------

def test_there_are_lessons():
    assert LESSONS, "no notebooks/*.ipynb"


@pytest.mark.parametrize("lesson", LESSONS, ids=[p.stem for p in LESSONS])
def test_lesson_in_browser(lesson, lab, browser):
    path = f"notebooks/{lesson.name}"
    with notebook_page(browser, lab, path) as page:
        opened, seconds = open_and_run(page, lab, path, LESSON_DEADLINE_S)
        found = problems(page)
        assert not found, f"{lesson.name} after running all cells: {found}"
        start = time.monotonic()
        interactions = check_explorers(page, explorer_calls(lesson))
        found = problems(page)
        assert not found, f"{lesson.name} after the interactions {interactions}: {found}"
        bars = page.locator(".jp-Notebook .widget-hprogress").count()
        warnings = stderr_texts(page)
        print(f"\n[browser] {lesson.stem}: opened in {opened:.1f} s, ran in {seconds:.1f} s; "
              f"{len(interactions)} explorer(s), interactions in {time.monotonic() - start:.1f} s: {interactions}; {bars} progress bar widget(s); "
              f"{len(warnings)} stderr output(s) {[w[:200] for w in warnings]}")


PROBE = [
    # a tvad_mini training bar (tqdm.auto) and a harmless stderr line and warning
    "import sys, warnings\nimport tvad_mini as tv\nenv = tv.make_env('moving_block')\n"
    "tv.train(tv.make_model('ae', env, hidden=16), tv.collect(env, 10, 4, seed=0), steps=3, progress=True)\n"
    "print('harmless', file=sys.stderr)\nwarnings.warn('harmless')",
    # a progress bar drawn as text
    "from tqdm import tqdm\nfor _ in tqdm(range(3)): pass",
    # widgets shown as text, and a figure shown as text
    "import ipywidgets as W, matplotlib.pyplot as plt\nprint(repr(W.VBox([W.IntSlider(3)])))\n"
    "print(repr(plt.figure())); plt.close('all')\n"
    # a Markdown table printed as text, and one rendered
    "from IPython.display import Markdown\nprint('| a | b |\\n|---|---|\\n| 1 | 2 |')\ndisplay(Markdown('| a | b |\\n|---|---|'))",
    # two explorers that redraw, one whose figure never changes, one whose redraw is partly
    # transparent and one whose redraw is blank
    "from tvad_mini import widgets\nwidgets.aliasing_explorer(env)",
    # (its slider has one value: the interaction takes the toggle buttons)
    "mode, one, shown = W.ToggleButtons(options=[1, 5]), W.IntSlider(0, 0, 0), widgets.FigureView()\n"
    "scene = lambda: env.draw([mode.value, 1]).figure\nmode.observe(lambda _: shown.redraw(scene), 'value')\n"
    "shown.redraw(scene)\nW.VBox([one, mode, shown])",
    "still, out = W.IntSlider(0, 0, 5), widgets.FigureView()\n"
    "out.redraw(lambda: env.draw([1, 1]).figure)\nW.VBox([still, out])",
    "import io\ndef png(transparent, blank=False):\n    fig = env.draw([2, 1]).figure\n    if blank: fig.clf()\n"
    "    buffer = io.BytesIO()\n    fig.savefig(buffer, format='png', transparent=transparent, facecolor='none' if transparent else 'white')\n"
    "    plt.close(fig)\n"
    "    return buffer.getvalue()\n"
    "see, faded = W.IntSlider(0, 0, 5), widgets.FigureView()\n"
    "faded.image.value = png(False)\nsee.observe(lambda _: setattr(faded.image, 'value', png(True)), 'value')\n"
    "W.VBox([see, faded])",
    "gone, blank = W.IntSlider(0, 0, 5), widgets.FigureView()\nblank.image.value = png(False)\n"
    "gone.observe(lambda _: setattr(blank.image, 'value', png(False, blank=True)), 'value')\nW.VBox([gone, blank])",
    "raise ValueError('probe failure')",
    "print('never runs')",
]


def test_checks_catch_failures(lab, browser):
    """The checks above find what they look for: a probe notebook with a failing cell, a text
    progress bar, widgets shown as text, a Markdown table printed as text, an explorer that
    never redraws, one whose redraw is partly transparent, one whose redraw is blank, and one
    that does not render."""
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(source) for source in PROBE])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, lab.root / "probe.ipynb")
    with notebook_page(browser, lab, "probe.ipynb") as page:
        open_and_run(page, lab, "probe.ipynb", 120)                 # stops at the failure, long before
        found = problems(page)
        assert found.pop("not run") == ["cell 9"]
        assert found.pop("errors") == ["cell 8: ValueError: probe failure"]
        assert [t.split(":")[0] for t in found.pop("tracebacks")] == ["cell 8"]
        assert [t.split(": ", 1)[1] for t in found.pop("text fallbacks")] == [
            "VBox(children=", "IntSlider(value=", "<Figure size 640x480 with"]
        assert [t.split(":")[0] for t in found.pop("tqdm as text")] == ["cell 1"]
        assert found.pop("markdown as text") == ["cell 2"]                      # the printed one only
        assert not found
        assert page.locator(".jp-Cell").nth(0).locator(".widget-hprogress").count() == 1   # the bar is a widget
        assert any("harmless" in text for text in stderr_texts(page))
        page.evaluate(MARK_EXPLORERS)
        for i, failure in ((2, "slider .* the figure did not change"), (3, "transparent pixel"), (4, "blank")):
            with pytest.raises(AssertionError, match=failure):
                interact(page.locator(f'[data-explorer="{i}"]'), 5)
        with pytest.raises(AssertionError, match="4 explorer"):
            page.evaluate("() => document.querySelectorAll('[data-explorer]').forEach(e => e.removeAttribute('data-explorer'))")
            page.evaluate("() => document.querySelectorAll('.widget-output')[1].remove()")
            check_explorers(page, expected=5, timeout_s=5)
