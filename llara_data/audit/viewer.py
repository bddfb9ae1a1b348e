"""Open a written `.rrd` with Rerun's own viewers: the native one (`rr.spawn`), or the web
viewer in a browser (a gRPC server sink and `rr.serve_web_viewer`).

The file's stores (its recording and its blueprints) are streamed to the viewer as they
are: `log_file_from_path` forwards an `.rrd` whole, and the stream that carries it takes
the recording's own application and recording id, so the viewer holds one recording,
the one in the file.
"""

from __future__ import annotations

import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import quote

if TYPE_CHECKING:  # rerun loads when a viewer is opened, not when the command line is built
    import rerun as rr

DEFAULT_WEB_PORT = 9090  # rerun's own defaults
DEFAULT_GRPC_PORT = 9876
DEFAULT_BIND = "127.0.0.1"  # not rerun's 0.0.0.0: the data of an audit is a warehouse's; ask to share it


def _stream_of(path: str | Path) -> rr.RecordingStream:
    """A recording stream that carries the file's recording under its own ids."""
    import rerun as rr
    from rerun.chunk import RrdReader

    (entry, *_) = RrdReader(path).recordings()
    return rr.RecordingStream(entry.application_id, recording_id=entry.recording_id)


def _rerun_beside_python() -> str | None:
    """The `rerun` launcher of this environment (rerun-sdk installs it beside the
    interpreter), for a process started without the environment on its PATH."""
    launcher = Path(sys.executable).with_name("rerun")
    return str(launcher) if launcher.is_file() else None


def spawn_viewer(path: str | Path, port: int = DEFAULT_GRPC_PORT) -> None:
    """Start the native viewer, detached (or use the one listening on `port` already), and
    stream `path` to it."""
    import rerun as rr

    rec = _stream_of(path)
    rr.spawn(port=port, recording=rec, executable_path=_rerun_beside_python())
    _send(rec, path)


def serve_web_viewer(
    path: str | Path, web_port: int = DEFAULT_WEB_PORT, grpc_port: int = DEFAULT_GRPC_PORT, bind: str = DEFAULT_BIND
) -> tuple[rr.RecordingStream, str]:
    """Serve `path` to web browsers: the recording from a gRPC server on `bind`, the
    viewer's page (code only, no data) from `rr.serve_web_viewer`. Returns the stream
    that holds the server (disconnect it to stop) and the URL to open. Raises
    RuntimeError when a port is taken."""
    import rerun as rr

    _check_free(bind, grpc_port)
    rec = _stream_of(path)
    sink = rr.GrpcServerSink(bind_ip=bind, port=grpc_port)
    rec.set_sinks(sink)
    try:
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=sink.uri)
    except RuntimeError as exc:
        rec.disconnect()
        raise RuntimeError(f"the web viewer did not start on port {web_port}: {exc}") from None
    _send(rec, path)
    host = "127.0.0.1" if bind in ("0.0.0.0", "::", "127.0.0.1") else bind
    return rec, web_viewer_url(web_port, grpc_port, host)


def web_viewer_url(web_port: int, grpc_port: int, host: str = "127.0.0.1") -> str:
    """The address a browser opens: the web viewer, told where the recording's server is."""
    proxy = f"rerun+http://{host}:{grpc_port}/proxy"
    return f"http://{host}:{web_port}/?url={quote(proxy, safe='')}"


def _send(rec: rr.RecordingStream, path: str | Path) -> None:
    rec.log_file_from_path(Path(path))
    rec.flush()


def _check_free(bind: str, port: int) -> None:
    """Rerun's gRPC sink only logs a taken port; say it here, as one error."""
    with socket.socket(socket.AF_INET6 if ":" in bind else socket.AF_INET) as probe:
        try:
            probe.bind((bind, port))
        except OSError as exc:
            raise RuntimeError(f"the recording's server cannot listen on {bind}:{port}: {exc.strerror}") from None
