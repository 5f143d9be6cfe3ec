"""Screenshots of a meteorot bag in a real viewer: Lichtblick in headless Chromium.

    python tools/viewer_screenshots.py [--lichtblick-web DIR] [--out docs/viewer]
                                       [--bag BAG] [--count N] [--keep DIR]

1. The bag: unless --bag names one, `meteorot run` of a small population
   with the shipped parameters but `statistics.use_sim_time` true (so that
   the bag's log times, and the viewer's timeline, are simulation time),
   overlapping flights (`simulator.release_rate`) and a display scale of the
   meshes (`simulator.mesh_display_scale`), into a temporary folder (kept
   with --keep).
2. A local HTTP server on 127.0.0.1 only (HTTP Range and CORS, as
   Lichtblick's remote-file source needs) serves the built Lichtblick web
   app, the bag's .mcap and the layouts: foxglove/meteorot_layout.json as
   shipped, and a copy of it that follows one meteoroid's frame.
3. Headless Chromium (Debian's `chromium`, driven by Playwright from PyPI
   with that executable; WebGL through SwiftShader) opens the bag with a
   layout at a time of its timeline, which is a seek after the bag opens,
   waits until the page is idle and the 3-D view has drawn, and saves a PNG
   into --out. What each one shows is printed (the meteoroids in flight at
   its time, from the bag).

Needs a built Lichtblick web app (a folder with its index.html: the
`web/.webpack` output of Lichtblick's web build), named by --lichtblick-web or
$LICHTBLICK_WEB (default ~/.cache/meteorot/lichtblick-web); `chromium`
(Debian package); `playwright` (PyPI; its browser download is not needed).
"""

from __future__ import annotations

import argparse
import copy
import datetime
import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

LAYOUT = ROOT / "foxglove" / "meteorot_layout.json"
DEFAULT_WEB = Path(os.environ.get("LICHTBLICK_WEB",
                                  Path.home() / ".cache" / "meteorot" / "lichtblick-web"))
CHROMIUM = "/usr/bin/chromium"
VIEWPORT = {"width": 1600, "height": 900}
# the population of the screenshots: the shipped parameters, but log times in
# simulation time, a few meteoroids released at seeded Poisson times so that
# several are in flight at once, and their meshes drawn 200,000 times their
# true size (2 km for the default 1 cm body, among the 100 km of the coma)
RUN_SETTINGS = ("statistics.use_sim_time=true", "simulator.release_rate=1.0e-3",
                "simulator.mesh_display_scale=200000.0")


class RangeHandler(http.server.SimpleHTTPRequestHandler):
    """Static files with HTTP Range requests and CORS (Lichtblick's remote file)."""

    def end_headers(self):
        self.send_header("Access-Control-Allow-Origin", "*")
        self.send_header("Access-Control-Allow-Headers", "Range")
        self.send_header("Access-Control-Expose-Headers",
                         "Content-Range, Content-Length, Accept-Ranges")
        self.send_header("Accept-Ranges", "bytes")
        super().end_headers()

    def do_OPTIONS(self):
        self.send_response(204)
        self.end_headers()

    def log_message(self, *args):
        pass

    def send_head(self):
        wanted = self.headers.get("Range")
        path = Path(self.translate_path(self.path))
        if not wanted or not wanted.startswith("bytes=") or not path.is_file():
            return super().send_head()
        size = path.stat().st_size
        first, _, last = wanted[len("bytes="):].partition("-")
        start = int(first) if first else max(0, size - int(last))
        end = min(int(last), size - 1) if first and last else size - 1
        if start >= size or start > end:
            self.send_error(416, "range not satisfiable")
            return None
        self.send_response(206)
        self.send_header("Content-Type", self.guess_type(str(path)))
        self.send_header("Content-Range", f"bytes {start}-{end}/{size}")
        self.send_header("Content-Length", str(end - start + 1))
        self.end_headers()
        f = path.open("rb")
        f.seek(start)
        self._range_left = end - start + 1
        return f

    def copyfile(self, source, outputfile):
        left = getattr(self, "_range_left", None)
        if left is None:
            return super().copyfile(source, outputfile)
        while left > 0:
            chunk = source.read(min(left, 1 << 16))
            if not chunk:
                break
            outputfile.write(chunk)
            left -= len(chunk)
        self._range_left = None


def serve(web: Path, data: Path):
    """A threaded server on 127.0.0.1: the web app at /, `data` under /data/."""
    class Handler(RangeHandler):
        def translate_path(self, path):
            route = path.split("?", 1)[0].split("#", 1)[0]
            if route.startswith("/data/"):
                return str(data / route[len("/data/"):])
            return super().translate_path(path)
    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(Handler, directory=str(web)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}"


def make_bag(folder: Path, count: int) -> Path:
    """`meteorot run` of the screenshots' population; its bag folder."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env.setdefault("AMENT_PREFIX_PATH", str(Path(sys.prefix)))
    command = [sys.executable, "-m", "meteorot_ros.cli", "run", "--output", str(folder),
               "--count", str(count), "--no-plots", "--quiet", "--timeout", "900"]
    for setting in RUN_SETTINGS:
        command += ["--set", setting]
    print("bag:", " ".join(command[2:]), flush=True)
    subprocess.run(command, check=True, env=env, cwd=ROOT)
    return folder / "bag"


def scene_at(bag: Path, stamp_ns: int) -> tuple:
    """(ids, size): the meteoroids whose mesh is in the scene at `stamp_ns` (the
    latest marker array at or before it: what a viewer gets after a seek),
    and the largest extent of their meshes as drawn [m]."""
    import numpy as np
    from rclpy.serialization import deserialize_message
    from meteorot_ros.bags.reader import read_bag
    from meteorot_ros.ros import conversions as conv
    latest = None
    for record in read_bag(bag, topics=[conv.TOPIC_MARKER]):
        if record.log_time_ns > stamp_ns:
            break
        latest = record
    if latest is None:
        return [], 0.0
    array = deserialize_message(latest.data, conv.TOPIC_TYPES[conv.TOPIC_MARKER])
    meshes = [m for m in array.markers if m.ns == conv.MARKER_NAMESPACE and m.action == 0]
    size = max((float(np.ptp([[p.x, p.y, p.z] for p in m.points], axis=0).max())
                for m in meshes), default=0.0)
    return sorted(m.id for m in meshes), size


def bag_times(bag: Path) -> tuple:
    """(first, last) log time of the bag [ns]."""
    from meteorot_ros.bags.reader import read_bag
    times = [r.log_time_ns for r in read_bag(bag)]
    return min(times), max(times)


def rfc3339(ns: int) -> str:
    seconds, rest = divmod(int(ns), 1_000_000_000)
    day = datetime.datetime.fromtimestamp(seconds, tz=datetime.timezone.utc)
    return day.strftime("%Y-%m-%dT%H:%M:%S") + f".{rest:09d}Z"


def follow_layout(layout: dict, frame: str, size: float) -> dict:
    """The shipped layout with its 3-D view following `frame`, the camera 4
    mesh sizes `size` off, the frame labels scaled down to the mesh."""
    layout = copy.deepcopy(layout)
    for key, config in layout["configById"].items():
        if key.startswith("3D!"):
            config["followTf"] = frame
            config["cameraState"]["distance"] = 4.0 * size
            config["cameraState"]["targetOffset"] = [0.0, 0.0, 0.0]
            config["scene"]["transforms"]["labelSize"] = size / 10.0
    return layout


# the app settings of the viewer (its local storage): times as seconds, since
# simulation time starts at 1 s and a date of 1970 would say nothing
APP_SETTINGS = {"studio.app-configuration.time.format": json.dumps("SEC")}


def screenshot(browser, url: str, path: Path, settle_s: float) -> None:
    page = browser.new_page(viewport=VIEWPORT)
    page.add_init_script("".join(f"localStorage.setItem({json.dumps(k)}, {json.dumps(v)});"
                                 for k, v in APP_SETTINGS.items()))
    errors = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(url, wait_until="networkidle", timeout=180_000)
    page.wait_for_selector("canvas", timeout=120_000)
    page.wait_for_load_state("networkidle", timeout=180_000)
    sidebar = page.locator('[data-testid="left-sidebar-button"]')
    if sidebar.count() == 1:            # close the left sidebar: room for the panels
        sidebar.click()
        page.mouse.move(VIEWPORT["width"] // 2, VIEWPORT["height"] - 5)   # no tooltip
    time.sleep(settle_s)                # the 3-D view draws on its own frames
    page.screenshot(path=str(path))
    page.close()
    print(f"screenshot: {path}" + (f" ({len(errors)} page errors: {errors[:2]})"
                                   if errors else ""), flush=True)


def shoot(web: Path, bag: Path, out: Path, settle_s: float) -> list:
    from playwright.sync_api import sync_playwright
    mcaps = sorted(bag.glob("*.mcap"))
    if len(mcaps) != 1:
        raise SystemExit(f"{bag}: expected one .mcap file, found {len(mcaps)}")
    first, last = bag_times(bag)
    data = Path(tempfile.mkdtemp(prefix="meteorot-viewer-"))
    shutil.copy(mcaps[0], data / "bag.mcap")
    layout = json.loads(LAYOUT.read_text())
    (data / "layout.json").write_text(json.dumps(layout))
    shots = []
    for name, fraction in (("mid_timeline", 0.5), ("three_quarters", 0.75)):
        stamp = first + int(fraction * (last - first))
        shots.append((name, stamp, "layout.json", *scene_at(bag, stamp)))
    name, stamp, _, ids, size = shots[0]
    if ids:
        (data / "follow.json").write_text(json.dumps(
            follow_layout(layout, f"meteoroid_{ids[0]}", size)))
        shots.append((f"follow_meteoroid_{ids[0]}", stamp, "follow.json", ids, size))
    server, base = serve(web, data)
    out.mkdir(parents=True, exist_ok=True)
    saved = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=CHROMIUM, headless=True,
                args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                      "--ignore-gpu-blocklist", "--no-sandbox"])
            for name, stamp, layout_file, ids, size in shots:
                url = (f"{base}/?ds=remote-file&ds.url={base}/data/bag.mcap"
                       f"&layoutUrl={base}/data/{layout_file}&time={rfc3339(stamp)}")
                path = out / f"lichtblick_{name}.png"
                print(f"{name}: sim time {stamp * 1e-9:.0f} s of {first * 1e-9:.0f}.."
                      f"{last * 1e-9:.0f} s; meshes in the scene: {ids} (largest "
                      f"{size:.0f} m as drawn)", flush=True)
                screenshot(browser, url, path, settle_s)
                saved.append(path)
            browser.close()
    finally:
        server.shutdown()
        shutil.rmtree(data, ignore_errors=True)
    return saved


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lichtblick-web", type=Path, default=DEFAULT_WEB,
                    help="a built Lichtblick web app: the folder of its index.html")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "viewer")
    ap.add_argument("--bag", type=Path, help="use this bag instead of making one")
    ap.add_argument("--count", type=int, default=8, help="meteoroids of the bag made")
    ap.add_argument("--keep", type=Path, help="keep the run made here (its bag, logs)")
    ap.add_argument("--settle", type=float, default=8.0,
                    help="seconds to let the 3-D view draw after the page is idle")
    args = ap.parse_args(argv)
    if not (args.lichtblick_web / "index.html").is_file():
        raise SystemExit(f"--lichtblick-web {args.lichtblick_web}: no index.html there (a "
                         f"built Lichtblick web app is needed; or set LICHTBLICK_WEB)")
    if not Path(CHROMIUM).is_file():
        raise SystemExit(f"{CHROMIUM}: not installed (Debian package chromium)")
    run_folder = args.keep or Path(tempfile.mkdtemp(prefix="meteorot-viewer-run-")) / "run"
    try:
        bag = args.bag or make_bag(run_folder, args.count)
        shoot(args.lichtblick_web, bag, args.out, args.settle)
    finally:
        if args.keep is None and args.bag is None:
            shutil.rmtree(run_folder.parent, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
