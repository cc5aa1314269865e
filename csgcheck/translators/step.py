"""A scene's exact B-rep (:mod:`csgcheck.translators.brep`) as a STEP file (ISO 10303-21,
AP214), which any CAD tool opens, and the STEP read back for the round-trip check
(:mod:`csgcheck.translators.step_check`).

**Unit.** A ``.RT`` file has no unit; STEP needs a length unit. csgcheck writes one scene unit
as one **millimetre** (``write.step.unit = MM``, OpenCASCADE's default, set explicitly on every
write since ``Interface_Static`` is process-wide), so the numbers in the file are the scene's
own numbers, unscaled, and a CAD tool shows a sphere of ``RADIUS = 100`` as 100 mm. The
choice is written in the header's FILE_DESCRIPTION; a reader wanting metres scales by 1e-3.

**Header.** FILE_NAME's name is the scene's name, its preprocessor version OpenCASCADE's and
its originating system csgcheck's (``APIHeaderSection_MakeHeader``, whose fields are ISO
10303-21 §8.2.2's); the product's name is the scene's (``write.step.product.name``).
OpenCASCADE doubles ``'`` and ``\\`` in a string (StepData_StepWriter) but writes other bytes
as they are, and ISO 10303-21 §7.3.3 allows only printable ASCII in a string: any other
character of a name is written as :func:`csgcheck.translators.escape.escape_char` spells it
(``\\xe9``). The time stamp is ``$SOURCE_DATE_EPOCH``'s when set (reproducible-builds.org's
convention), so the same scene and versions give the same bytes; otherwise the current UTC time.

**Quiet.** OpenCASCADE's STEP writer and reader print their statistics through the default
messenger's printers to stdout (witnesses.md); :func:`quiet` takes the printers off for the
call and puts them back, so nothing of OpenCASCADE's reaches csgcheck's output.
"""

from __future__ import annotations

import contextlib
import datetime
import os
import tempfile
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

from csgcheck.scenes import images
from csgcheck.translators.escape import escape_char

#: The length unit one scene unit is written as (``Interface_Static`` ``write.step.unit``).
UNIT = "MM"
#: The unit in words, for the header and ``convert``'s report.
UNIT_NAME = "millimetre"
#: The application protocol written (``write.step.schema``): AP214, which every CAD reader takes.
SCHEMA = "AP214IS"

#: The messenger is process-wide: one quiet section at a time.
_QUIET_LOCK = threading.RLock()


class StepError(Exception):
    """OpenCASCADE could not write or read a STEP file: the message is one line."""


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """OpenCASCADE's default messenger without its printers for the ``with`` block
    (``Message::DefaultMessenger()``, ``Message_Messenger::RemovePrinter``): the STEP
    translator's statistics go nowhere instead of to stdout."""
    from OCP.Message import Message

    with _QUIET_LOCK:
        messenger = Message.DefaultMessenger_s()
        printers = [messenger.Printers().Value(i) for i in range(1, messenger.Printers().Size() + 1)]
        for p in printers:
            messenger.RemovePrinter(p)
        try:
            yield
        finally:
            for p in printers:
                messenger.AddPrinter(p)


def ascii_text(text: str) -> str:
    """``text`` with every character outside printable ASCII written as
    :func:`~csgcheck.translators.escape.escape_char` does (a STEP string holds printable ASCII
    only, ISO 10303-21 §7.3.3; OpenCASCADE doubles the ``'`` and ``\\`` itself)."""
    return "".join(c if " " <= c <= "~" else escape_char(c) for c in text)


def time_stamp() -> str:
    """ISO 8601 UTC time for FILE_NAME: ``$SOURCE_DATE_EPOCH``'s when it holds an integer,
    else now."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "")
    when = (
        datetime.datetime.fromtimestamp(int(epoch), datetime.UTC)
        if epoch.isascii() and epoch.isdigit()
        else datetime.datetime.now(datetime.UTC)
    )
    return when.strftime("%Y-%m-%dT%H:%M:%S")


def csgcheck_version() -> str:
    """``csgcheck X`` from the installed distribution (``csgcheck`` when it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"csgcheck {version('csgcheck')}"
    except PackageNotFoundError:
        return "csgcheck"


def _shape(brep_or_shape):
    return getattr(brep_or_shape, "shape", brep_or_shape)


def _header(model, name: str, description: Sequence[str], occt: str) -> None:
    """FILE_NAME and FILE_DESCRIPTION of ``model`` (a StepData_StepModel)."""
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.OCP.collections import HArray1_TCollection_HAsciiString
    from OCP.TCollection import TCollection_HAsciiString

    def text(s: str) -> TCollection_HAsciiString:
        return TCollection_HAsciiString(ascii_text(s))

    def texts(items: Sequence[str]) -> HArray1_TCollection_HAsciiString:
        arr = HArray1_TCollection_HAsciiString(1, max(1, len(items)))
        for i, s in enumerate(items or [""], 1):
            arr.SetValue(i, text(s))
        return arr

    h = APIHeaderSection_MakeHeader(model)
    h.SetName(text(name))
    h.SetTimeStamp(text(time_stamp()))
    h.SetAuthor(texts(["csgcheck"]))
    h.SetOrganization(texts([""]))
    h.SetPreprocessorVersion(text(occt))
    h.SetOriginatingSystem(text(csgcheck_version()))
    h.SetAuthorisation(text(""))
    h.SetDescription(texts(list(description)))
    h.Apply(model)


def description(scene_name: str, notes: Sequence[str] = ()) -> list[str]:
    """FILE_DESCRIPTION's lines: what the file is, its unit, and ``notes`` (a half-space's
    clipping box)."""
    return [
        f"csgcheck scene {scene_name}: the CSG of its solids as exact B-rep",
        f"unit: {UNIT_NAME} (one .RT unit written as 1 mm; .RT files have no unit)",
        *notes,
    ]


def to_bytes(brep_or_shape, scene_name: str = "scene", notes: Sequence[str] = ()) -> bytes:
    """The STEP file of ``brep_or_shape`` (a :class:`~csgcheck.translators.brep.Brep` or a
    TopoDS_Shape) as bytes; ``scene_name`` heads it, ``notes`` join its description.

    Raises
    ------
    StepError
        OpenCASCADE could not transfer or write the shape.
    """
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    from csgcheck.translators import brep

    shape = _shape(brep_or_shape)
    with quiet(), tempfile.TemporaryDirectory(prefix="csgcheck-step-") as tmp:
        writer = STEPControl_Writer()  # its first construction declares the write.step.* statics
        for key, value in (
            ("write.step.unit", UNIT),
            ("write.step.schema", SCHEMA),
            ("write.step.product.name", ascii_text(scene_name)),
        ):
            Interface_Static.SetCVal_s(key, value)
        status = writer.Transfer(shape, STEPControl_AsIs)
        if status != IFSelect_ReturnStatus.IFSelect_RetDone:
            raise StepError(f"OpenCASCADE's STEP writer could not transfer the shape ({status.name})")
        _header(writer.Model(), scene_name, description(scene_name, notes), brep.version())
        path = Path(tmp) / "scene.step"  # an ASCII name: OpenCASCADE takes the path as bytes
        status = writer.Write(str(path))
        if status != IFSelect_ReturnStatus.IFSelect_RetDone or not path.is_file():
            raise StepError(f"OpenCASCADE's STEP writer failed ({status.name})")
        return path.read_bytes()


def write(brep_or_shape, path: str | Path, scene_name: str = "scene", notes: Sequence[str] = ()) -> None:
    """Write :func:`to_bytes` to ``path`` atomically (``images.write_bytes_atomic``: a
    failure leaves no partial file)."""
    images.write_bytes_atomic(path, to_bytes(brep_or_shape, scene_name, notes))


def read(path: str | Path):
    """The shape of the STEP file ``path`` (all its roots as one TopoDS_Shape), for the round
    trip.

    Raises
    ------
    StepError
        The file cannot be read or holds no shape.
    """
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPControl import STEPControl_Reader

    with quiet():
        reader = STEPControl_Reader()
        status = reader.ReadFile(str(path))
        if status != IFSelect_ReturnStatus.IFSelect_RetDone:
            raise StepError(f"{path}: OpenCASCADE's STEP reader refused the file ({status.name})")
        if reader.TransferRoots() < 1:
            raise StepError(f"{path}: the STEP file holds no shape OpenCASCADE can transfer")
        return reader.OneShape()


def read_bytes(data: bytes):
    """:func:`read` of a STEP file's bytes (through a temporary file: OpenCASCADE reads paths)."""
    with tempfile.TemporaryDirectory(prefix="csgcheck-step-") as tmp:
        path = Path(tmp) / "scene.step"
        path.write_bytes(data)
        return read(path)


def header_fields(data: bytes) -> dict[str, str]:
    """FILE_NAME's name and the two versions, and FILE_DESCRIPTION's lines, as OpenCASCADE's
    reader reads them back from ``data`` (what a CAD tool shows)."""
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.STEPControl import STEPControl_Reader

    with quiet(), tempfile.TemporaryDirectory(prefix="csgcheck-step-") as tmp:
        path = Path(tmp) / "scene.step"
        path.write_bytes(data)
        reader = STEPControl_Reader()
        if reader.ReadFile(str(path)).name != "IFSelect_RetDone":
            raise StepError("OpenCASCADE's STEP reader refused the file")
        h = APIHeaderSection_MakeHeader(reader.StepModel())
        return {
            "name": h.Name().ToCString(),
            "preprocessor": h.PreprocessorVersion().ToCString(),
            "originating_system": h.OriginatingSystem().ToCString(),
            "description": "\n".join(h.DescriptionValue(i).ToCString() for i in range(1, h.NbDescription() + 1)),
        }
