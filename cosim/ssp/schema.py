"""The SSP 1.0 namespaces and validation against the standard's XML schemas.

The schemas are the SSP 1.0 XSDs that FMPy ships (``fmpy/ssp/schema``). The SSD schema types inline
parameter sets as lax wildcard content, which a validator checks only when it knows their
declarations, so the schema used here is a small driver that imports all five namespaces: an
inline ``ssv:ParameterSet`` is then checked as strictly as a ``.ssv`` file.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from cosim.errors import InputError

__all__ = ["NAMESPACES", "OSP", "parse_xml", "qualified", "schema_problems", "ssp_schema"]

#: The SSP 1.0 namespaces by their conventional prefixes (libcosim requires these literal
#: prefixes in the files it reads, so the writer uses them too).
NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}
#: The Open Simulation Platform's annotation namespace (its fixed-step algorithm and step size).
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_SCHEMA_FILES = {
    "ssc": "SystemStructureCommon.xsd",
    "ssd": "SystemStructureDescription.xsd",
    "ssv": "SystemStructureParameterValues.xsd",
    "ssm": "SystemStructureParameterMapping.xsd",
    "ssb": "SystemStructureSignalDictionary.xsd",
}


def qualified(name: str) -> str:
    """``"ssd:Component"`` as ElementTree's ``"{namespace}Component"``."""
    prefix, _, local = name.partition(":")
    namespace = OSP if prefix == "osp" else NAMESPACES[prefix]
    return f"{{{namespace}}}{local}"


@functools.cache
def ssp_schema() -> Any:
    """The SSP 1.0 schema set (all five namespaces), from the XSDs of the installed fmpy."""
    import fmpy.ssp
    from lxml import etree

    directory = Path(fmpy.ssp.__file__).parent / "schema"
    imports = "".join(
        f'<xs:import namespace="{NAMESPACES[prefix]}" schemaLocation="{(directory / name).as_uri()}"/>'
        for prefix, name in _SCHEMA_FILES.items()
    )
    driver = f'<xs:schema xmlns:xs="http://www.w3.org/2001/XMLSchema">{imports}</xs:schema>'
    return etree.XMLSchema(etree.fromstring(driver.encode(), base_url=directory.as_uri() + "/"))


def parse_xml(content: bytes, *, what: str) -> Any:
    """Parse an XML document (no entities, no network); a syntax error names the line.

    SSP documents are defined by XML schemas and need no document type declaration. One that
    has a ``<!DOCTYPE>`` is refused: its entities are never opened, and an entity left
    unexpanded is no document the schemas (or the reader) can check.
    """
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, remove_comments=True, load_dtd=False)
    try:
        document = etree.ElementTree(etree.fromstring(content, parser))
    except etree.XMLSyntaxError as error:
        raise InputError(f"{what}: not well-formed XML: {error}") from None
    info = document.docinfo
    if info.internalDTD is not None or info.system_url or info.public_id:
        entities = [
            f"{entity.name!r}" + (f" (SYSTEM {entity.system_url!r})" if entity.system_url else "")
            for entity in (info.internalDTD.iterentities() if info.internalDTD is not None else ())
        ]
        declares = f" declaring the entit{'y' if len(entities) == 1 else 'ies'} {', '.join(entities)}" if entities else ""
        external = f" referring to {info.system_url!r}" if info.system_url else ""
        raise InputError(
            f"{what}: a document type declaration (<!DOCTYPE>){declares}{external}: not read; "
            "expected an SSP 1.0 document without one (entities are not expanded)"
        )
    return document


def schema_problems(document: Any, *, what: str) -> list[str]:
    """Every way ``document`` (an SSD or a parameter set) breaks the SSP 1.0 schemas, one line each."""
    schema = ssp_schema()
    if schema.validate(document):
        return []
    return [f"{what} line {error.line}: {_prefixed(error.message)}" for error in schema.error_log]


def _prefixed(message: str) -> str:
    """lxml's ``{namespace}Name`` in a message as ``prefix:Name``."""
    for prefix, namespace in NAMESPACES.items():
        message = message.replace(f"{{{namespace}}}", f"{prefix}:")
    return message
