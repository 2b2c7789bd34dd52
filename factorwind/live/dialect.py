"""factorwind's MAVLink dialect and connections that speak it.

``factorwind.xml`` (beside this module) includes ArduPilot's dialect (which includes ``common``) and adds
PX4's ``ESC_INFO`` (290) and ``ESC_STATUS`` (291), which the installed pymavlink's dialects lack.  On first
use it is compiled by pymavlink's own generator (``pymavlink.generator.mavgen``, MAVLink 2, Python) into a
cache folder, ``$FACTORWIND_CACHE`` or ``$XDG_CACHE_HOME/factorwind`` or ``~/.cache/factorwind``, under a
name that holds a hash of the XML, the included file and the pymavlink version, so a new pymavlink or an
edited XML compiles afresh; later runs import the cached module (compiling takes a few seconds).
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import os
import sys
import threading
from contextlib import redirect_stdout
from pathlib import Path
from types import ModuleType

from factorwind.errors import FactorwindError

NAME = "factorwind"
XML = Path(__file__).with_name("factorwind.xml")
INSTALL_HINT = "pip install 'factorwind[live]' (pymavlink>=2.4, foxglove-sdk>=0.9)"

_lock = threading.Lock()
_module: ModuleType | None = None


class LiveError(FactorwindError):
    """The live MAVLink path cannot run: a missing package, a bad connection string, a link error."""


def import_pymavlink():
    """(pymavlink, mavutil, mavgen, mavparse) with MAVLink 2 selected; one line naming what to install if absent."""
    os.environ.setdefault("MAVLINK20", "1")  # before mavutil is imported: it picks its wire protocol then
    try:
        import pymavlink
        from pymavlink import mavutil
        from pymavlink.generator import mavgen, mavparse
    except ImportError:
        raise LiveError(f"the live MAVLink path needs pymavlink: {INSTALL_HINT}") from None
    return pymavlink, mavutil, mavgen, mavparse


def cache_dir() -> Path:
    """Where compiled dialects are kept."""
    if os.environ.get("FACTORWIND_CACHE"):
        return Path(os.environ["FACTORWIND_CACHE"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "factorwind"


def mavlink() -> ModuleType:
    """The compiled dialect module (``MAVLink``, ``MAVLink_*_message``, ``MAVLINK_MSG_ID_*``), compiled once."""
    global _module
    with _lock:
        if _module is not None:
            return _module
        pymavlink, _, mavgen, mavparse = import_pymavlink()
        base = Path(pymavlink.__file__).parent / "dialects" / "v20" / "ardupilotmega.xml"
        if not base.is_file():
            raise LiveError(f"{base}: pymavlink's ardupilotmega.xml is missing; reinstall pymavlink")
        text = XML.read_text()
        version = getattr(pymavlink, "__version__", "") or _dist_version()
        digest = hashlib.sha256(text.encode() + base.read_bytes() + version.encode()).hexdigest()[:16]
        folder = cache_dir() / "mavlink"
        target = folder / f"{NAME}_{digest}.py"
        if not target.is_file():
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise LiveError(f"{folder}: cannot create the dialect cache: {exc.strerror}") from None
            # the include, resolved to the installed file; compiled beside the target, renamed into place
            xml = folder / f".{NAME}_{digest}.{os.getpid()}.xml"
            xml.write_text(text.replace("<include>ardupilotmega.xml</include>", f"<include>{base}</include>"))
            tmp = folder / f".{NAME}_{digest}.{os.getpid()}.py"
            opts = mavgen.Opts(str(tmp), wire_protocol=mavparse.PROTOCOL_2_0, language="Python3", validate=False)
            try:
                with redirect_stdout(io.StringIO()) as out:
                    ok = mavgen.mavgen(opts, [str(xml)])
                if not ok or not tmp.is_file():
                    raise LiveError(f"{XML}: pymavlink's generator failed: {out.getvalue().strip()[-300:]}")
                os.replace(tmp, target)
            finally:
                xml.unlink(missing_ok=True)
                tmp.unlink(missing_ok=True)
        spec = importlib.util.spec_from_file_location(f"factorwind_mavlink_{digest}", target)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
        _module = module
        return module


def _dist_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pymavlink")
    except PackageNotFoundError:
        return ""


def connect(url: str, *, source_system: int = 1, source_component: int = 191, input: bool = True):
    """A pymavlink connection (``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``, ``tcpin:…``, a
    serial device ``/dev/ttyACM0[,BAUD]``) speaking factorwind's dialect as MAVLink 2.

    ``source_system`` / ``source_component`` stamp what this end sends (default: system 1, component 191,
    MAV_COMP_ID_ONBOARD_COMPUTER).  One-line :class:`LiveError` for a connection that cannot be opened.
    """
    _, mavutil, _, _ = import_pymavlink()
    mod = mavlink()
    # mavutil builds a connection's parser from its module-level dialect
    mavutil.mavlink, mavutil.current_dialect = mod, NAME
    try:
        conn = mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component,
                                          input=input, autoreconnect=True)
    except (OSError, ValueError) as exc:
        raise LiveError(f"--mavlink {url}: cannot open the connection: {exc}") from None
    except Exception as exc:  # pymavlink raises bare Exceptions for some bad strings
        raise LiveError(f"--mavlink {url}: cannot open the connection: {exc}") from None
    conn.mav = mod.MAVLink(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION, conn.first_byte = "2.0", False
    return conn
