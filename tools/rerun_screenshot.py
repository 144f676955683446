"""Screenshot a recording in rerun's web viewer, rendered by headless Chromium on this machine.

Usage: python tools/rerun_screenshot.py RRD OUT.png [--size 1600x1000] [--timeout 180]
       [--viewer web|native] [--renderer webgl|webgpu] [--verbose] [--keep-logs DIR]

Interface (the default, --viewer web):
  1. `rerun --serve-web --bind 127.0.0.1 RRD` (the rerun CLI beside this Python, rerun-sdk 0.41) serves
     the web viewer over HTTP and the recording over its gRPC proxy, both on 127.0.0.1, free ports.
  2. Debian's Chromium (`chromium` on PATH, or --chromium) runs headless with software WebGL 2
     (SwiftShader through ANGLE: no GPU, no display), driven over the DevTools protocol on a pipe
     (--remote-debugging-pipe: no debugging port, no driver package).
  3. It opens http://127.0.0.1:WEB/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3AGRPC%2Fproxy and waits for the
     viewer to start (the page sets window._handle), for the recording to arrive (the viewer's own copy,
     handle.save_recording(), stops growing) and for rendering to settle (two screenshots a second apart
     are identical), then writes OUT.png (--size pixels, dark theme).
--viewer native is the fallback: rerun's native viewer under Xvfb on Mesa's software Vulkan writes the
screenshot itself (shoot_native). Every phase has a timeout (--timeout seconds) and fails with its name,
rerun's errors, the browser's console errors and the tail of rerun's log. Both children, and every
process group they started, are ended on success, failure, Ctrl-C and SIGTERM.

Nothing phones home. rerun runs with a fresh XDG config in which `rerun analytics disable` ran first.
Chromium resolves no host names (--host-resolver-rules maps every name to NOTFOUND; the pages use
127.0.0.1 literals) and runs with background networking, component updates, sync and crash reports
off. The web viewer still tries four hosts (its analytics endpoint, the latest-release and examples
checks, and the page's web font); those requests fail to resolve and are printed as blocked.
Exit status: 0 written, 1 failed (message on stderr), 2 bad arguments.
"""
import argparse
import base64
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

RERUN = Path(sys.executable).with_name("rerun")
ANSI = re.compile(r"\x1b\[[0-9;]*m")
# What the page fails to fetch because every host name is blocked: expected, so not repeated in errors.
BLOCKED_NOISE = ("Failed to fetch", "ERR_NAME_NOT_RESOLVED", "Failed to load examples")


class ScreenshotError(RuntimeError):
    """A phase failed; the message says which and why."""


VERBOSE = False


def log(text: str) -> None:
    """Progress on stderr with --verbose."""
    if VERBOSE:
        print(f"rerun_screenshot: {text}", file=sys.stderr, flush=True)


def free_port() -> int:
    """A loopback TCP port that was free a moment ago (the server binds it right after)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(predicate, timeout_s: float, what: str, period_s: float = 0.5, details=lambda: ""):
    """Call predicate until it returns a truthy value; raise ScreenshotError naming `what` on timeout."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise ScreenshotError(f"timed out after {timeout_s:.0f} s waiting for {what}{details()}")
        time.sleep(period_s)


def proc_stat(pid: int) -> list[str] | None:
    """Fields of /proc/PID/stat after the command name (state, ppid, pgrp, ...), or None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def alive(pid: int) -> bool:
    st = proc_stat(pid)
    return st is not None and st[0] != "Z"


def pgid_of(pid: int) -> int | None:
    st = proc_stat(pid)
    return int(st[2]) if st else None


def descendants(root: int) -> set[int]:
    """Every live process below root, from /proc's parent links."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (st := proc_stat(int(entry))):
            children.setdefault(int(st[1]), []).append(int(entry))
    found, todo = set(), [root]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


class Process:
    """A child in its own process group, its output in a log file; stop() ends the whole group."""

    def __init__(self, argv, log_path: Path, env=None, **kwargs):
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env, start_new_session=True, **kwargs)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tree(self) -> set[int]:
        """The child and its live descendants (taken before a graceful exit orphans them)."""
        return descendants(self.proc.pid) | {self.proc.pid}

    def stop(self, tree: set[int] | None = None, grace_s: float = 3.0) -> None:
        """End the child's process group and every group led by one of its descendants (Chromium's
        browser process starts a session of its own under Debian's wrapper script), TERM then KILL."""
        tree = (tree or set()) | self.tree()
        groups = {pgid for pid in tree if (pgid := pgid_of(pid)) in tree}
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if not (self.alive() or any(alive(p) for p in tree - {self.proc.pid})):
                break
            for pgid in groups:
                try:
                    os.killpg(pgid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + grace_s
            while time.monotonic() < deadline and (self.alive() or any(alive(p) for p in tree - {self.proc.pid})):
                time.sleep(0.05)
        self.proc.wait()
        self._log.close()

    def lines(self) -> list[str]:
        """The log so far, without terminal colour codes."""
        return ANSI.sub("", self.log_path.read_text(errors="replace")).splitlines()

    def tail(self, n: int = 15) -> str:
        return "\n".join(self.lines()[-n:])

    def errors(self) -> list[str]:
        """rerun's ERROR lines (e.g. 'Failed to import data from file ... Not an RRD file')."""
        return [line for line in self.lines() if " ERROR " in line]


def start_rerun(rrd: Path, work: Path) -> tuple[Process, str]:
    """Serve the web viewer and the recording on 127.0.0.1; return the process and the page URL."""
    env = dict(os.environ, XDG_CONFIG_HOME=str(work / "config"), XDG_DATA_HOME=str(work / "data"),
               RERUN_ANALYTICS="0")
    # Analytics off in the config this rerun reads, before the serving process first starts.
    subprocess.run([str(RERUN), "analytics", "disable"], env=env, check=True, capture_output=True, timeout=60)
    web, grpc = free_port(), free_port()
    server = Process([str(RERUN), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
                      "--port", str(grpc), "--hide-welcome-screen", str(rrd)], work / "rerun.log", env=env)
    proxy = f"rerun+http://127.0.0.1:{grpc}/proxy"
    page = f"http://127.0.0.1:{web}/?url={urllib.parse.quote(proxy, safe='')}"

    def up():
        if not server.alive():
            raise ScreenshotError(f"rerun exited with {server.proc.returncode}:\n{server.tail()}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2) as r:
                return r.status == 200
        except OSError:
            return False

    wait_until(up, 60, f"rerun's web viewer on 127.0.0.1:{web}", details=lambda: f"\n{server.tail()}")
    return server, page


class Chromium:
    """Headless Chromium driven over --remote-debugging-pipe (NUL-terminated JSON on fds 3 and 4)."""

    def __init__(self, exe: str, work: Path, size: tuple[int, int], renderer: str):
        to_child_r, to_child_w = os.pipe()
        from_child_r, from_child_w = os.pipe()
        argv = [exe, "--headless=new", "--no-sandbox", "--remote-debugging-pipe",
                f"--user-data-dir={work / 'chromium-profile'}", f"--window-size={size[0]},{size[1]}",
                "--no-first-run", "--no-default-browser-check", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--disable-quic", "--disable-extensions",
                "--disable-default-apps", "--metrics-recording-only", "--disable-breakpad",
                "--disable-crash-reporter",
                "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
                # Software rendering: no GPU and no display here.
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
        if renderer == "webgpu":
            argv += ["--enable-unsafe-webgpu", "--enable-features=Vulkan", "--use-webgpu-adapter=swiftshader"]

        def child_fds():  # runs in the child between fork and exec
            os.dup2(to_child_r, 3)
            os.dup2(from_child_w, 4)

        self.process = Process(argv, work / "chromium.log", preexec_fn=child_fds, close_fds=False)
        os.close(to_child_r)
        os.close(from_child_w)
        self._out = os.fdopen(to_child_w, "wb", buffering=0)
        self._in = os.fdopen(from_child_r, "rb", buffering=0)
        self._next_id = 0
        self._replies: dict[int, dict] = {}
        self._cond = threading.Condition()
        self.events: list[dict] = []
        self._closed = False
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        buf = b""
        while True:
            chunk = self._in.read(65536)
            if not chunk:
                break
            buf += chunk
            *messages, buf = buf.split(b"\0")
            for raw in messages:
                msg = json.loads(raw)
                with self._cond:
                    if "id" in msg:
                        self._replies[msg["id"]] = msg
                    else:
                        self.events.append(msg)
                    self._cond.notify_all()
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def call(self, method: str, params=None, session: str | None = None, timeout_s: float = 30.0) -> dict:
        """Send one DevTools command and wait for its reply; raise ScreenshotError on error or timeout."""
        with self._cond:
            self._next_id += 1
            mid = self._next_id
        msg = {"id": mid, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        self._out.write(json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while mid not in self._replies:
                if self._closed:
                    raise ScreenshotError(f"Chromium closed its pipe during {method}:\n{self.process.tail()}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ScreenshotError(f"Chromium did not answer {method} within {timeout_s:.0f} s")
                self._cond.wait(left)
            reply = self._replies.pop(mid)
        if "error" in reply:
            raise ScreenshotError(f"{method} failed: {reply['error']}")
        return reply.get("result", {})

    def stop(self) -> None:
        tree = self.process.tree()
        try:
            if self.process.alive():
                self.call("Browser.close", timeout_s=5)
        except (ScreenshotError, OSError):
            pass
        self.process.stop(tree)
        for f in (self._out, self._in):
            try:
                f.close()
            except OSError:
                pass


class Page:
    """One tab: navigation, JS evaluation, screenshots, and what its console and network said."""

    def __init__(self, browser: Chromium, size: tuple[int, int]):
        self.b = browser
        target = browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session = browser.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable")
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": size[0], "height": size[1], "deviceScaleFactor": 1, "mobile": False})
        # The viewer follows the system theme; headless Chromium reports light. Rerun's own look is dark.
        self.call("Emulation.setEmulatedMedia", {"features": [{"name": "prefers-color-scheme", "value": "dark"}]})

    def call(self, method: str, params=None, timeout_s: float = 30.0) -> dict:
        return self.b.call(method, params, session=self.session, timeout_s=timeout_s)

    def evaluate(self, expression: str, timeout_s: float = 30.0):
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                "awaitPromise": True}, timeout_s=timeout_s)
        if "exceptionDetails" in result:
            raise ScreenshotError(f"page script failed: {result['exceptionDetails'].get('text')}: "
                                  f"{result['exceptionDetails'].get('exception', {}).get('description')}")
        return result["result"].get("value")

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"}, timeout_s=60)["data"])

    def console(self, levels=("error", "warning")) -> list[str]:
        """Console messages, exceptions and browser log entries of the given levels, in order."""
        lines = []
        for ev in list(self.b.events):
            p, m = ev.get("params", {}), ev.get("method")
            if m == "Runtime.consoleAPICalled" and p.get("type") in levels:
                lines.append(f"console.{p['type']}: " + " ".join(str(a.get("value", a.get("description", "")))
                                                                 for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                lines.append(f"exception: {d.get('text')} {d.get('exception', {}).get('description', '')}")
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") in levels:
                lines.append(f"log.{p['entry']['level']}: {p['entry'].get('text')}")
        return lines

    def off_loopback_requests(self) -> list[str]:
        """URLs the page tried to fetch from anywhere but 127.0.0.1 (all of them fail to resolve)."""
        urls = []
        for ev in list(self.b.events):
            if ev.get("method") == "Network.requestWillBeSent":
                url = ev["params"]["request"]["url"]
                host = urllib.parse.urlsplit(url).hostname
                if urllib.parse.urlsplit(url).scheme in ("http", "https", "ws", "wss") and host != "127.0.0.1":
                    urls.append(url)
        return urls


# The viewer page (index.html of rerun's web viewer) sets window._handle once the Wasm app has started
# and shows its failures (crash, failed start, unsupported browser) as text in #center_text.
STATE_JS = """(() => {
  const h = window._handle;
  const text = (document.getElementById('center_text') || {}).innerText || '';
  let panicked = false, panic = '', recording = -1;
  if (h) {
    try { panicked = h.has_panicked(); panic = panicked ? String(h.panic_message()) : ''; } catch (e) {}
    if (!panicked) { try { recording = h.save_recording().length; } catch (e) { recording = -1; } }
  }
  return {started: !!h, panicked, panic, recording, text};
})()"""


def shoot(rrd: Path, out: Path, size: tuple[int, int], timeout_s: float, renderer: str, chromium: str,
          work: Path) -> dict:
    """Do the whole run; return timings in seconds. Raises ScreenshotError."""
    t0 = time.monotonic()
    server = browser = page = None
    try:
        server, url = start_rerun(rrd, work)
        url += f"&renderer={renderer}"
        browser = Chromium(chromium, work, size, renderer)
        page = Page(browser, size)
        t_serve = time.monotonic() - t0
        page.call("Page.navigate", {"url": url})

        def details():
            errors = [e.splitlines()[0] for e in page.console() if not any(n in e for n in BLOCKED_NOISE)]
            return ("\nbrowser console:\n  " + "\n  ".join(errors[-8:]) if errors else "") + \
                   f"\nrerun log:\n  " + "\n  ".join(server.tail(6).splitlines()) + \
                   "\n(--keep-logs DIR keeps rerun's and Chromium's logs)"

        def state():
            if not server.alive():
                raise ScreenshotError(f"rerun exited with {server.proc.returncode}:\n{server.tail()}")
            if server.errors():
                raise ScreenshotError("rerun could not serve the recording:\n  " + "\n  ".join(server.errors()))
            if not browser.process.alive():
                raise ScreenshotError(f"Chromium exited with {browser.process.proc.returncode}:\n"
                                      f"{browser.process.tail()}")
            s = page.evaluate(STATE_JS)
            if s["panicked"]:
                raise ScreenshotError(f"the rerun web viewer crashed: {s['panic']}{details()}")
            if any(k in s["text"] for k in ("error occurred", "too old", "has crashed")):
                raise ScreenshotError(f"the rerun web viewer failed to start: {s['text'].strip()}{details()}")
            return s

        wait_until(lambda: state()["started"], timeout_s, "the rerun web viewer to start (Wasm loaded, "
                   "graphics context created)", details=details)
        t_started = time.monotonic() - t0
        log(f"{t_started:5.1f} s: the viewer has started")
        sizes = []

        def loaded():
            sizes.append(state()["recording"])
            log(f"{time.monotonic() - t0:5.1f} s: the viewer holds {sizes[-1]} bytes of the recording")
            # The viewer's re-encoding of the same data varies by a few bytes (metadata), so "stopped
            # growing" means three samples within 1 % of each other.
            last = sizes[-3:]
            return len(last) == 3 and min(last) > 0 and max(last) - min(last) <= 0.01 * max(last)

        wait_until(loaded, timeout_s, "the recording to arrive in the viewer", period_s=1.0,
                   details=lambda: f" (viewer's copy, bytes: {sizes[-5:]}){details()}")
        t_loaded = time.monotonic() - t0
        shots = [page.screenshot()]

        def settled():
            time.sleep(1.0)
            state()
            shots.append(page.screenshot())
            log(f"{time.monotonic() - t0:5.1f} s: screenshot {len(shots)}, "
                f"{'same as' if shots[-1] == shots[-2] else 'differs from'} the one before")
            return shots[-1] == shots[-2]

        wait_until(settled, timeout_s, "the rendering to settle (two identical screenshots a second apart)",
                   period_s=0.0, details=details)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(shots[-1])
        blocked = page.off_loopback_requests()
        return {"serve_s": t_serve, "started_s": t_started, "loaded_s": t_loaded,
                "total_s": time.monotonic() - t0, "recording_bytes": sizes[-1],
                "blocked_requests": blocked, "console_errors": page.console(("error",))}
    finally:
        if browser:
            browser.stop()
        if server:
            server.stop()


def shoot_native(rrd: Path, out: Path, size: tuple[int, int], timeout_s: float, work: Path) -> dict:
    """The fallback: rerun's native viewer under Xvfb, Vulkan on Mesa's lavapipe (llvmpipe), writing
    the screenshot itself (--screenshot-to). Needs xvfb-run and mesa-vulkan-drivers; Mesa's OpenGL
    (WGPU_BACKEND=gl) fails here: the adapter cannot draw to R32Float. The screenshot is at the
    viewer's 2 pixels per point, so it is twice --size. Run in an empty network namespace (unshare -n,
    loopback only) where that is allowed, so that nothing can leave the machine."""
    xvfb = shutil.which("xvfb-run")
    if not xvfb:
        raise ScreenshotError("xvfb-run not found: apt-get install xvfb mesa-vulkan-drivers")
    env = dict(os.environ, XDG_CONFIG_HOME=str(work / "config"), XDG_DATA_HOME=str(work / "data"),
               XDG_RUNTIME_DIR=str(work), RERUN_ANALYTICS="0", WGPU_BACKEND="vulkan")
    subprocess.run([str(RERUN), "analytics", "disable"], env=env, check=True, capture_output=True, timeout=60)
    argv = [xvfb, "-a", "-s", f"-screen 0 {size[0]}x{size[1]}x24", str(RERUN), "--bind", "127.0.0.1",
            "--port", str(free_port()), "--window-size", f"{size[0]}x{size[1]}", "--screenshot-to", str(out),
            str(rrd)]
    netns = shutil.which("unshare")
    if netns and subprocess.run([netns, "-n", "true"], capture_output=True).returncode == 0:
        argv = [netns, "-n", "sh", "-c", 'ip link set lo up 2>/dev/null; exec "$@"', "sh"] + argv
    t0 = time.monotonic()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    viewer = Process(argv, work / "rerun.log", env=env)
    try:
        viewer.proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        raise ScreenshotError(f"the native viewer wrote no screenshot within {timeout_s:.0f} s:\n{viewer.tail()}")
    finally:
        viewer.stop()
    if viewer.proc.returncode != 0 or not out.exists():
        raise ScreenshotError(f"the native viewer exited with {viewer.proc.returncode} and no screenshot:\n"
                              f"{viewer.tail()}")
    total = time.monotonic() - t0
    return {"started_s": float("nan"), "loaded_s": float("nan"), "total_s": total, "blocked_requests": [],
            "console_errors": []}


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 1600x1000")
    if not (200 <= w <= 8000 and 200 <= h <= 8000):
        raise argparse.ArgumentTypeError(f"--size {text!r}: each side must be 200..8000 pixels")
    return w, h


def interrupt(signum, frame):
    """SIGTERM handler: unwind like Ctrl-C."""
    raise KeyboardInterrupt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rrd", type=Path, help="the recording (.rrd)")
    ap.add_argument("out", type=Path, help="the screenshot to write (.png)")
    ap.add_argument("--size", type=parse_size, default=(1600, 1000), help="viewport, pixels (1600x1000)")
    ap.add_argument("--timeout", type=float, default=180.0, help="seconds allowed for each phase (180)")
    ap.add_argument("--viewer", choices=("web", "native"), default="web",
                    help="web: rerun's web viewer in headless Chromium (default); native: the native "
                         "viewer under Xvfb with Mesa's software Vulkan")
    ap.add_argument("--renderer", choices=("webgl", "webgpu"), default="webgl",
                    help="the viewer's graphics backend (webgl: SwiftShader WebGL 2, works here)")
    ap.add_argument("--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser"),
                    help="Chromium executable (default: chromium on PATH)")
    ap.add_argument("--verbose", action="store_true", help="print progress on stderr")
    ap.add_argument("--keep-logs", type=Path, help="copy rerun's and Chromium's logs into this folder")
    args = ap.parse_args(argv)
    global VERBOSE
    VERBOSE = args.verbose
    if not args.rrd.is_file():
        ap.error(f"{args.rrd}: no such recording")
    if args.out.suffix.lower() != ".png":
        ap.error(f"{args.out}: the screenshot must be a .png")
    if args.viewer == "web" and not args.chromium:
        ap.error("chromium not found on PATH: install Debian's (apt-get install chromium) or pass --chromium")
    if not RERUN.exists():
        ap.error(f"{RERUN}: no rerun CLI beside this Python (pip install 'rerun-sdk==0.41.*')")
    # SIGTERM ends the run like Ctrl-C, so the finally clauses stop both process groups.
    signal.signal(signal.SIGTERM, interrupt)
    with tempfile.TemporaryDirectory(prefix="rerun-screenshot-") as tmp:
        work = Path(tmp)
        try:
            if args.viewer == "web":
                r = shoot(args.rrd.resolve(), args.out, args.size, args.timeout, args.renderer, args.chromium,
                          work)
            else:
                r = shoot_native(args.rrd.resolve(), args.out.resolve(), args.size, args.timeout, work)
        except ScreenshotError as e:
            print(f"rerun_screenshot: {args.rrd}: {e}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print("rerun_screenshot: interrupted", file=sys.stderr)
            return 1
        finally:
            if args.keep_logs:
                args.keep_logs.mkdir(parents=True, exist_ok=True)
                for name in ("rerun.log", "chromium.log"):
                    if (work / name).exists():
                        shutil.copy(work / name, args.keep_logs / name)
    if args.viewer == "native":
        print(f"{args.out}: native-viewer screenshot of {args.rrd} ({args.size[0]}x{args.size[1]} points), "
              f"written in {r['total_s']:.1f} s")
        return 0
    print(f"{args.out}: {args.size[0]}x{args.size[1]} screenshot of {args.rrd} "
          f"(viewer started {r['started_s']:.1f} s, recording loaded {r['loaded_s']:.1f} s, "
          f"written {r['total_s']:.1f} s; {len(r['blocked_requests'])} off-loopback requests blocked)")
    for url in sorted(set(r["blocked_requests"])):
        print(f"  blocked: {url}")
    for line in r["console_errors"]:
        if not any(n in line for n in BLOCKED_NOISE):
            print(f"  browser: {line.splitlines()[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
