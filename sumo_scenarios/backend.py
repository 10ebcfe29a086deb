"""One running SUMO simulation, driven in-process through libsumo or over TraCI.

libsumo and traci are imported lazily (inside :func:`import_api`), so importing this
package never fails when SUMO is missing; starting a simulation then raises
:class:`SumoNotAvailableError` with the install command. Any error SUMO reports (a bad
file, an unknown vehicle, a crashed server) is re-raised as :class:`SumoError` saying what
was being done, with SUMO's own message.

Backends:

* ``"libsumo"`` (default): SUMO as a C++ library in this process, the fastest. libsumo
  holds one global simulation per process, so :class:`Simulation` keeps a process-wide
  owner and refuses a second libsumo simulation while one is open (close the first, use
  ``backend="traci"``, or scale with processes).
* ``"traci"``: a ``sumo`` (or, with ``gui=True``, ``sumo-gui``) server process on a free
  local port; any number per process. :meth:`Simulation.close` ends the server and waits
  for it; a finaliser does the same if the owner is garbage-collected unclosed.

``load`` restarts the simulation with new options (how an env resets); it is cheap
(milliseconds) for a one-edge network.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import tempfile
import weakref
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

BACKENDS = ("libsumo", "traci")
INSTALL_HINT = "install SUMO with: pip install 'iamarl[sumo]'  (eclipse-sumo, libsumo, traci, sumolib)"

_LIBSUMO_OWNER: list[int] = []  # id() of the Simulation holding libsumo, if any


class SumoError(RuntimeError):
    """SUMO failed, or was used in a way it does not support; the message says which."""


class SumoNotAvailableError(SumoError):
    """SUMO (libsumo, traci or the binaries) is not installed."""


def sumo_home() -> str | None:
    """``SUMO_HOME`` of the ``eclipse-sumo`` package, or the environment's."""
    try:
        import sumo
    except ImportError:
        return os.environ.get("SUMO_HOME")
    return str(sumo.SUMO_HOME)


def sumo_environment() -> dict[str, str]:
    """The process environment with ``SUMO_HOME`` set (quiets SUMO's lookup warnings)."""
    env = dict(os.environ)
    home = sumo_home()
    if home and "SUMO_HOME" not in env:
        env["SUMO_HOME"] = home
    return env


def sumo_tool(name: str) -> str:
    """Absolute path of a SUMO binary (``sumo``, ``sumo-gui``, ``netconvert``)."""
    try:
        import sumolib
    except ImportError as error:
        raise SumoNotAvailableError(f"sumolib is not installed; {INSTALL_HINT}") from error
    home = sumo_home()
    if home and "SUMO_HOME" not in os.environ:
        os.environ["SUMO_HOME"] = home
    path = sumolib.checkBinary(name)
    if not os.path.isabs(path) or not os.access(path, os.X_OK):
        raise SumoNotAvailableError(f"SUMO binary {name!r} not found (SUMO_HOME={home!r}); {INSTALL_HINT}")
    return str(path)


def import_api(backend: str) -> Any:
    """The ``libsumo`` or ``traci`` module (lazy import with a clear error)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    home = sumo_home()
    if home and "SUMO_HOME" not in os.environ:
        os.environ["SUMO_HOME"] = home
    try:
        if backend == "libsumo":
            import libsumo

            return libsumo
        import traci

        return traci
    except ImportError as error:
        message = f"the SUMO backend {backend!r} cannot be imported ({error}); {INSTALL_HINT}"
        raise SumoNotAvailableError(message) from error


def _sumo_exceptions(api: Any) -> tuple[type[BaseException], ...]:
    if hasattr(api, "TraCIException"):
        errors: list[type[BaseException]] = [api.TraCIException]
        if hasattr(api, "FatalTraCIError"):
            errors.append(api.FatalTraCIError)
        return tuple(errors)
    from traci.exceptions import FatalTraCIError, TraCIException

    return (TraCIException, FatalTraCIError, OSError)


def _close_traci(connection: Any, process: subprocess.Popen[bytes] | None) -> None:
    """Close a TraCI connection and make sure its server process is gone."""
    with contextlib.suppress(Exception):
        connection.close(wait=True)
    if process is not None and process.poll() is None:
        process.kill()
        with contextlib.suppress(Exception):
            process.wait(timeout=10)


class Simulation:
    """A SUMO simulation on one backend; ``api`` exposes ``vehicle``, ``simulation`` etc."""

    def __init__(self, backend: str = "libsumo", *, gui: bool = False) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
        if gui and backend != "traci":
            raise ValueError("gui=True needs backend='traci' (libsumo has no GUI)")
        self.backend = backend
        self.gui = gui
        self.api: Any = None
        self._module: Any = None
        self._errors: tuple[type[BaseException], ...] = ()
        self._process: subprocess.Popen[bytes] | None = None
        self._stderr: Any = None
        self._finalizer: weakref.finalize | None = None
        self._libsumo_output = ""

    @property
    def running(self) -> bool:
        return self.api is not None

    # ---------------------------------------------------------------- lifecycle
    def start_or_load(self, args: Sequence[str]) -> None:
        """Start SUMO with ``args`` (options after the binary), or reload it with them."""
        if self.running:
            with self.errors("reloading the simulation"), self._captured_output():
                self.api.load(list(args))
            return
        try:
            self._module = import_api(self.backend)
            self._errors = _sumo_exceptions(self._module)
            if self.backend == "libsumo":
                self._start_libsumo(args)
            else:
                self._start_traci(args)
        except BaseException:
            self.close()  # nothing half-started stays behind
            raise

    @contextlib.contextmanager
    def _captured_output(self) -> Iterator[None]:
        """libsumo: keep what SUMO prints to stderr while starting or loading (its exception
        then only says "Process Error"), for the :class:`SumoError` message."""
        if self.backend != "libsumo":
            yield
            return
        sys.stderr.flush()
        with tempfile.TemporaryFile() as sink:
            saved = os.dup(2)
            os.dup2(sink.fileno(), 2)
            try:
                yield
            finally:
                os.dup2(saved, 2)
                os.close(saved)
                sink.seek(0)
                self._libsumo_output = sink.read().decode(errors="replace").strip()

    def _start_libsumo(self, args: Sequence[str]) -> None:
        libsumo = self._module
        if _LIBSUMO_OWNER and _LIBSUMO_OWNER[0] != id(self):
            raise SumoError(
                "libsumo runs one simulation per process and another SUMO env holds it; close() that env "
                "first, use backend='traci', or run more simulations as separate processes"
            )
        if libsumo.simulation.isLoaded():
            raise SumoError("a libsumo simulation was started outside iamarl in this process; close it first")
        with self.errors("starting libsumo"), self._captured_output():
            libsumo.start([sumo_tool("sumo"), *args])
        _LIBSUMO_OWNER[:] = [id(self)]
        self.api = libsumo
        self._finalizer = weakref.finalize(self, _close_libsumo, id(self))

    def _start_traci(self, args: Sequence[str]) -> None:
        import sumolib.miscutils

        traci = self._module
        binary = sumo_tool("sumo-gui" if self.gui else "sumo")
        extra = ["--start", "--quit-on-end"] if self.gui else []
        port = sumolib.miscutils.getFreeSocketPort()
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the server
        try:
            self._process = subprocess.Popen(
                [binary, *args, *extra, "--remote-port", str(port)],
                stdout=subprocess.DEVNULL,
                stderr=self._stderr,
                env=sumo_environment(),
            )
        except OSError as error:
            raise SumoError(f"cannot run the SUMO binary {binary}: {error}") from error
        connection: Any = _NoConnection()
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # traci prints its connection retries
                connection = traci.connect(port, numRetries=400, proc=self._process, waitBetweenRetries=0.025)
            connection.simulation.getTime()  # SUMO accepts the client before it loads the files
        except Exception as error:
            with contextlib.suppress(Exception):
                self._process.wait(timeout=5)
            message = self._server_stderr()
            _close_traci(connection, self._process)
            self._process = None
            raise SumoError(f"SUMO (TraCI server) failed to start: {message or error}") from error
        self.api = connection
        self._finalizer = weakref.finalize(self, _close_traci, connection, self._process)

    def _server_stderr(self) -> str:
        """What SUMO printed: the TraCI server's stderr, or libsumo's last start/load output."""
        if self.backend == "libsumo":
            return self._libsumo_output
        if self._stderr is None:
            return ""
        self._stderr.seek(0)
        return self._stderr.read().decode(errors="replace").strip()

    def close(self) -> None:
        """End the simulation; leaves no SUMO process and no libsumo state behind."""
        if self._finalizer is not None:
            self._finalizer()  # runs the close function once
            self._finalizer = None
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None
        self.api = None
        self._process = None

    @property
    def process(self) -> subprocess.Popen[bytes] | None:
        """The TraCI server process (None for libsumo or when closed)."""
        return self._process

    # ---------------------------------------------------------------- errors
    @property
    def exceptions(self) -> tuple[type[BaseException], ...]:
        """The backend's exception types (for ``except``; wrap them with :meth:`error`)."""
        return self._errors

    def error(self, error: BaseException, doing: str) -> SumoError:
        """A :class:`SumoError` for SUMO's ``error`` ("SUMO error while <doing>: ...")."""
        detail = str(error) or type(error).__name__
        if self._process is not None:  # a TraCI server that quit: let it finish writing
            with contextlib.suppress(Exception):
                self._process.wait(timeout=2)
        log = self._server_stderr()
        if log and log not in detail:
            detail = f"{detail}\n{log}"
        return SumoError(f"SUMO error while {doing}: {detail}")

    @contextlib.contextmanager
    def errors(self, doing: str) -> Iterator[None]:
        """Re-raise SUMO's exceptions as :class:`SumoError` ("SUMO error while <doing>: ...")."""
        try:
            yield
        except self._errors as error:
            raise self.error(error, doing) from error


class _NoConnection:
    def close(self, wait: bool = True) -> None:
        pass


def _close_libsumo(owner: int) -> None:
    if not _LIBSUMO_OWNER or _LIBSUMO_OWNER[0] != owner:
        return
    try:
        import libsumo

        if libsumo.simulation.isLoaded():
            libsumo.close()
    except Exception:  # best effort at teardown
        pass
    finally:
        _LIBSUMO_OWNER.clear()


def libsumo_loaded() -> bool:
    """Whether a libsumo simulation is open in this process (False if libsumo is missing)."""
    try:
        import libsumo
    except ImportError:
        return False
    return bool(libsumo.simulation.isLoaded())


def sumo_args(
    net: Path,
    routes: Path,
    *,
    step_length: float,
    seed: int,
    lateral_resolution: float = 0.0,
    max_depart_delay: float = 5.0,
    extra: Sequence[str] = (),
) -> list[str]:
    """The options every env simulation runs with (after the binary)."""
    args = [
        "--net-file", str(net),
        "--route-files", str(routes),
        "--step-length", repr(float(step_length)),
        "--seed", str(int(seed)),
        "--begin", "0",
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--duration-log.disable", "true",
        "--xml-validation", "never",
        "--collision.action", "warn",
        "--collision.check-junctions", "false",
        "--time-to-teleport", "-1",
        "--max-depart-delay", repr(float(max_depart_delay)),
    ]  # fmt: skip
    if lateral_resolution > 0.0:
        args += ["--lateral-resolution", repr(float(lateral_resolution))]
    return args + list(extra)
