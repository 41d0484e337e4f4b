"""A headless Chromium driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``:
JSON messages ending in a NUL byte, written to the browser's fd 3 and read from its fd 4), for
the viewer's browser test: no port, no extra package, every request the page makes observed
(``Network.requestWillBeSent``) and every non-local one blocked."""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import time

__all__ = ["chromium", "Browser"]

#: URL schemes a self-contained page may load (its own file, inline data, its own blobs)
LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:")


def chromium() -> str | None:
    """The path of Debian's chromium (or another chromium / chrome on PATH), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    """One headless browser with one page target. ``requests`` lists every URL the page asked
    for; ``console`` its console messages and exceptions."""

    def __init__(self, binary: str, width: int = 800, height: int = 600, timeout: float = 60.0):
        self.timeout = timeout
        r_cdp, w_ours = os.pipe()   # we write commands, the browser reads fd 3
        r_ours, w_cdp = os.pipe()   # the browser writes fd 4, we read
        self._tmp = tempfile.mkdtemp(prefix="hbe-chromium-")
        args = [binary, "--headless=new", "--no-sandbox", "--disable-gpu-sandbox", "--remote-debugging-pipe",
                "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                "--no-first-run", "--no-default-browser-check", "--disable-extensions",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-default-apps", "--metrics-recording-only", "--mute-audio",
                # nothing resolves: a request that escaped the blocking would fail, not leave the machine
                "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9",
                f"--user-data-dir={self._tmp}", f"--window-size={width},{height}", "about:blank"]

        def fds():
            os.dup2(r_cdp, 3)
            os.dup2(w_cdp, 4)

        self._log = open(os.path.join(self._tmp, "stderr.log"), "wb")
        # fds 3 and 4 are set in the child before exec, and kept open through it
        self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._log,
                                     preexec_fn=fds, pass_fds=(3, 4))
        os.close(r_cdp)
        os.close(w_cdp)
        self._w, self._r = w_ours, r_ours
        self._buf = b""
        self._id = 0
        self.events = []
        self.requests = []
        self.console = []
        self.session = None
        self.width, self.height = width, height
        targets = self.call("Target.getTargets")["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = self.call("Target.attachToTarget", targetId=page["targetId"], flatten=True)["sessionId"]
        self.call("Network.enable")
        # every request off this machine is refused (and still observed: requestWillBeSent comes first)
        self.call("Network.setBlockedURLs", urls=["http://*", "https://*", "ws://*", "wss://*", "ftp://*"])
        self.call("Page.enable")
        self.call("Runtime.enable")
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)

    # -- the protocol ---------------------------------------------------------------------------
    def _send(self, msg: dict) -> None:
        os.write(self._w, json.dumps(msg).encode() + b"\0")

    def _read(self, deadline: float) -> dict:
        import select

        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no message from chromium in time")
            ready, _, _ = select.select([self._r], [], [], left)
            if ready:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    err = self.stderr()[-2000:]
                    raise RuntimeError(f"chromium closed the pipe; its stderr ends: {err}")
                self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def _note(self, msg: dict) -> None:
        method = msg.get("method")
        if method == "Network.requestWillBeSent":
            self.requests.append(msg["params"]["request"]["url"])
        elif method == "Runtime.consoleAPICalled":
            self.console.append(" ".join(str(a.get("value", a.get("description", ""))) for a in msg["params"]["args"]))
        elif method == "Runtime.exceptionThrown":
            d = msg["params"]["exceptionDetails"]
            self.console.append("exception: " + str(d.get("exception", {}).get("description", d.get("text"))))
        self.events.append(method)

    def call(self, method: str, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if self.session is not None and not method.startswith("Target."):
            msg["sessionId"] = self.session
        self._send(msg)
        deadline = time.monotonic() + self.timeout
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self._note(reply)

    # -- what the test does ---------------------------------------------------------------------
    def evaluate(self, expression: str):
        out = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in out:
            raise RuntimeError(f"{expression}: {out['exceptionDetails']}")
        return out["result"].get("value")

    def open(self, url: str, ready: str = "document.body && document.body.getAttribute('data-hbe-ready') === '1'",
             timeout: float | None = None) -> None:
        """Navigate to ``url`` and wait until ``ready`` (a JavaScript expression) is true."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + (timeout or self.timeout)
        while not self.evaluate(f"!!({ready})"):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url}: not ready in time; console: {self.console[-5:]}")
            time.sleep(0.1)

    def screenshot(self) -> bytes:
        """A PNG of the viewport."""
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def stderr(self) -> str:
        """What chromium wrote to its stderr so far."""
        try:
            with open(os.path.join(self._tmp, "stderr.log"), "rb") as f:
                return f.read().decode(errors="replace")
        except OSError:
            return ""

    def nonlocal_requests(self) -> list:
        return [u for u in self.requests if not u.startswith(LOCAL_SCHEMES)]

    def close(self) -> None:
        try:
            self._send({"id": 0, "method": "Browser.close"})
        except OSError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._log.close()
        for fd in (self._w, self._r):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
