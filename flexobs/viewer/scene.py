"""The replay scene: meshcat commands built once, then saved as a page or served live.

Also the meshcat windows that need no server (one records the commands of a scene, one renders
the static page in this process), living with meshcat's server subprocess (waiting for it,
stopping it on Ctrl-C or SIGTERM), and the one way flexobs imports meshcat.
"""

from __future__ import annotations

import contextlib
import html as html_lib
import io
import os
import signal
import subprocess
import threading
import time
import warnings
from pathlib import Path

from ..errors import ReplayOutputError

__all__ = [
    "ReplayScene", "wait_for_servers", "terminate_as_interrupt", "import_meshcat",
    "RecordingWindow",
]  # fmt: skip


def import_meshcat():
    """meshcat, imported without the DeprecationWarning its server module raises on import."""
    with warnings.catch_warnings():
        # meshcat 0.3.2 imports zmq.eventloop.ioloop, deprecated since pyzmq 17
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.servers.zmqserver  # noqa: F401 - imported here, under the filter

    return meshcat


class RecordingWindow:
    """A meshcat window that only records the commands sent to it."""

    def __init__(self) -> None:
        self.commands: list = []

    def send(self, command) -> None:
        """Record ``command``.

        Parameters
        ----------
        command : meshcat command
            What a visualizer sends to its window.
        """
        self.commands.append(command)


class _OfflineWindow:
    """A meshcat window that keeps the scene tree in this process instead of in a server.

    ``get_scene`` runs meshcat's own server code for the static page on that tree, so the
    page is the one ``Visualizer.static_html()`` gives with a server.
    """

    def __init__(self) -> None:
        import_meshcat()
        from meshcat.servers.tree import SceneTree
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        self._bridge = ZMQWebSocketBridge
        self.tree = SceneTree()
        self.zmq_socket = self  # meshcat's handler answers through zmq_socket.send
        self._reply = b""

    # the part of a zmq socket meshcat's handler uses
    def send(self, data) -> None:
        if isinstance(data, bytes):
            self._reply = data
            return
        import umsgpack

        lowered = data.lower()
        # single-precision floats: the animation is most of the page and needs no more
        packed = umsgpack.packb(lowered, force_float_precision="single")
        self._handle([lowered["type"].encode(), lowered["path"].encode(), packed])

    def forward_to_websockets(self, frames) -> None:
        pass  # no browser is connected

    def get_scene(self) -> str:
        self._handle([b"get_scene"])
        return self._reply.decode("utf-8")

    def _handle(self, frames) -> None:
        self._bridge.handle_zmq(self, frames)


class ReplayScene:
    """A replay built by :func:`flexobs.build_scene`: meshcat commands, ready to serve or save.

    Attributes
    ----------
    robot_name : str
        The robot drawn.
    time_span : tuple of float
        First and last time of the result shown [s].
    speed : float
        Playback speed, 1 for real time, 0.25 for four times slower [-].
    fps : float
        Animation frames per second of playback [1/s].
    n_frames : int
        Number of animation frames.
    velocity_scale : float
        Bar length per unit joint velocity [m per rad/s] (or [s] for prismatic joints).
    deflection_gain : float
        Magnification of the deflection q2 - q1 on the gauges [-].
    html_path : pathlib.Path or None
        Where :meth:`write_html` last wrote the page.
    url : str or None
        The meshcat server's address once :meth:`serve` has run.
    visualizer : meshcat.Visualizer or None
        The live visualizer once :meth:`serve` has run.

    Parameters
    ----------
    commands : list
        The meshcat commands that draw the scene and its animation.
    **info
        The attributes above from ``robot_name`` to ``deflection_gain``, by name.
    """

    def __init__(self, commands: list, **info) -> None:
        self._commands = commands
        self.robot_name: str = info["robot_name"]
        self.time_span: tuple[float, float] = info["time_span"]
        self.speed: float = info["speed"]
        self.fps: float = info["fps"]
        self.n_frames: int = info["n_frames"]
        self.velocity_scale: float = info["velocity_scale"]
        self.deflection_gain: float = info["deflection_gain"]
        self.html_path: Path | None = None
        self.url: str | None = None
        self.visualizer = None
        self._owns_server = False

    @property
    def playback_duration(self) -> float:
        """Length of the animation at the chosen speed [s]."""
        return (self.time_span[1] - self.time_span[0]) / self.speed

    # -------------------------------------------------------------- static page
    def static_html(self) -> str:
        """The scene and its animation as one self-contained HTML page (three.js inline).

        It is meshcat's own ``Visualizer.static_html()``, computed without a server (with
        single-precision numbers, which keeps the page small).
        """
        meshcat = import_meshcat()

        visualizer = meshcat.Visualizer(window=_OfflineWindow())
        self.send(visualizer)
        return visualizer.static_html()

    def write_html(self, path: str | Path) -> Path:
        """Write :meth:`static_html` to ``path`` (folders created); returns the path.

        Parameters
        ----------
        path : str or pathlib.Path
            The HTML file to write.

        Raises
        ------
        ReplayOutputError
            If the file cannot be written; no partial file is left behind.
        """
        path = Path(path)
        text = self.static_html()
        partial = path.with_name(path.name + ".part")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            partial.write_text(text, encoding="utf-8")
            partial.replace(path)
        except OSError as exc:
            with contextlib.suppress(OSError):
                partial.unlink()
            raise ReplayOutputError(f"cannot write the replay page {str(path)!r}: {exc}") from exc
        self.html_path = path
        return path

    # -------------------------------------------------------------- live server
    def send(self, visualizer) -> None:
        """Send the scene to a meshcat visualizer (for instance one already open in a notebook).

        Parameters
        ----------
        visualizer : meshcat.Visualizer
            The visualizer.
        """
        for command in self._commands:
            visualizer.window.send(command)

    def serve(self, *, quiet: bool = False) -> str:
        """Start meshcat's server on localhost, load the scene and return its URL.

        No browser is opened. The server runs until :meth:`close` (or the end of the Python
        process).

        Parameters
        ----------
        quiet : bool
            Do not print the URL.

        Raises
        ------
        ReplayOutputError
            If meshcat's server cannot be started.
        """
        meshcat = import_meshcat()

        if self.visualizer is None:
            try:
                # meshcat prints two lines about the URL; flexobs prints one of its own
                with contextlib.redirect_stdout(io.StringIO()):
                    self.visualizer = meshcat.Visualizer()
            except Exception as exc:  # noqa: BLE001 - meshcat raises bare Exception and zmq errors
                raise ReplayOutputError(f"cannot start meshcat's server: {exc}") from exc
            self._owns_server = True
            self.url = self.visualizer.url()
            _drain(self.visualizer.window.server_proc)
        self.send(self.visualizer)
        if not quiet:
            print(f"meshcat replay of {self.robot_name!r}: {self.url}", flush=True)
        return self.url

    def wait(self) -> None:
        """Block until the server started by :meth:`serve` stops, or Ctrl-C (or SIGTERM)."""
        wait_for_servers([self])

    def close(self) -> None:
        """Stop the server started by :meth:`serve`, if any."""
        if self.visualizer is None:
            return
        window = self.visualizer.window
        with contextlib.suppress(Exception):
            window.zmq_socket.close(linger=0)
        process = getattr(window, "server_proc", None) if self._owns_server else None
        if process is not None:
            _stop_server(process)
        self.visualizer = None
        self.url = None
        self._owns_server = False

    def __enter__(self) -> ReplayScene:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _repr_html_(self) -> str:
        """Jupyter display: the live viewer when served, else the static page inline."""
        if self.url is not None:
            source = f'src="{html_lib.escape(self.url)}"'
        else:
            source = f'srcdoc="{html_lib.escape(self.static_html(), quote=True)}"'
        return (
            '<div style="height: 480px; width: 100%; resize: both; overflow: hidden">'
            f'<iframe {source} style="width: 100%; height: 100%; border: none"></iframe></div>'
        )

    def __repr__(self) -> str:
        start, end = self.time_span
        return (
            f"ReplayScene(robot={self.robot_name!r}, t={start:g}..{end:g} s, "
            f"speed={self.speed:g}, frames={self.n_frames}, url={self.url!r})"
        )


# ----------------------------------------------------------------- meshcat's server subprocess
def wait_for_servers(scenes) -> None:
    """Block until every server the scenes started has stopped, or Ctrl-C (or SIGTERM).

    The servers keep running; stop them with :meth:`ReplayScene.close`.

    Parameters
    ----------
    scenes : iterable of ReplayScene
        Scenes whose servers were started by :meth:`ReplayScene.serve`.
    """
    processes = [
        process
        for scene in scenes
        if (process := getattr(getattr(scene.visualizer, "window", None), "server_proc", None))
    ]
    with terminate_as_interrupt(), contextlib.suppress(KeyboardInterrupt):
        while any(process.poll() is None for process in processes):
            time.sleep(0.2)


@contextlib.contextmanager
def terminate_as_interrupt():
    """Within the block, SIGTERM raises KeyboardInterrupt like Ctrl-C (main thread only).

    Python's default SIGTERM ends the process without running ``finally`` blocks, which would
    leave meshcat's server subprocess running.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


def _drain(process) -> None:
    """Read and drop what meshcat's server prints (a line per browser connection), so that a
    long session never fills the pipes meshcat gave it and blocks it."""
    for stream in (process.stdout, process.stderr):
        if stream is not None:
            threading.Thread(target=_discard, args=(stream,), daemon=True).start()


def _discard(stream) -> None:
    # os.read on the descriptor, not stream.read: a buffered read holds the stream's lock while
    # it waits, and _stop_server's close() would then wait for it.
    with contextlib.suppress(OSError, ValueError):
        descriptor = stream.fileno()
        while os.read(descriptor, 4096):
            pass


def _stop_server(process) -> None:
    """Terminate meshcat's server subprocess (kill it after 5 s) and close its pipes."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    for stream in (process.stdout, process.stderr):
        if stream is not None:
            stream.close()
