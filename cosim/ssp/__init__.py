"""SSP 1.0 packages of the closed loop: build the archive, read it into a master :class:`~cosim.system.System`,
validate it and describe it.

Layout of ``build/FuzzyDSCPlatform.ssp`` (sources in ``ssp/``, installed as package data)::

    SystemStructure.ssd              one flat system: reference, plant, controller and the loop's connections
    resources/MotionReference.fmu, resources/FuzzyDSCController.fmu, resources/Platform4DOF.fmu
    resources/<set>[_<component>].ssv  every set, bound to the components it changes (relative names)
    resources/recorded_profile.csv   the table the set recorded_profile names

Parameter names follow the SSP rule that a name is relative to the element the set is applied to. Each
component lists the default set first (OSP libcosim applies only the first binding of each component, only
with component-relative names), its alternatives (Ecos picks component bindings by set name), then the
default again (every binding applies in order, so the default wins).  A set picked by name
(:func:`load_ssp` ``parameter_set=``) is applied after the SSD's bindings: every binding of that name, or an
unbound .ssv file at the system level.  Files that parameters name are resolved inside the package
(:mod:`~cosim.ssp.files`).

Modules: :mod:`~cosim.ssp.archive` (hostile archives refused, the extraction folder's lifetime),
:mod:`~cosim.ssp.xmlsafety` (no DTD, no network, schemas, prefixes), :mod:`~cosim.ssp.model` (the parsed
data), :mod:`~cosim.ssp.reader` (SSD and SSV files), :mod:`~cosim.ssp.files` (files named by parameters), :mod:`~cosim.ssp.resolver` (checked against the FMUs,
:func:`load_ssp`), :mod:`~cosim.ssp.validation`, :mod:`~cosim.ssp.describe`, :mod:`~cosim.ssp.writer`, :mod:`~cosim.ssp.loop`
(a flat SSD as plain tuples).
"""

from ..errors import SspError
from .archive import MAX_COMPRESSION_RATIO, MAX_MEMBERS, MAX_UNCOMPRESSED_BYTES, SspPackage, open_package
from .describe import describe_ssp
from .loop import read_loop
from .model import Ssd
from .reader import list_parameter_sets, read_ssd
from .resolver import load_ssp
from .validation import validate_ssp
from .writer import build_ssp
from .xmlsafety import MAX_XML_BYTES, NS

__all__ = [
    "MAX_COMPRESSION_RATIO",
    "MAX_MEMBERS",
    "MAX_UNCOMPRESSED_BYTES",
    "MAX_XML_BYTES",
    "NS",
    "Ssd",
    "SspError",
    "SspPackage",
    "build_ssp",
    "describe_ssp",
    "list_parameter_sets",
    "read_loop",
    "load_ssp",
    "open_package",
    "read_ssd",
    "validate_ssp",
]
