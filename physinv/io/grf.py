"""Ground reaction forces from an OpenSim ExternalLoads setup (``.xml`` + its ``.mot``), no OpenSim.

Only what the importer needs for gait events: the vertical force of each ExternalForce, i.e.
column ``<force_identifier>y`` of the data file (OpenSim's ground frame is y-up), named by the
body the force is applied to.
"""
from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from physinv.errors import PhysinvInputError
from physinv.io.sto import PhysinvDataWarning, Table, read_table

__all__ = ["ExternalForceSpec", "read_external_loads", "vertical_grf"]


@dataclass
class ExternalForceSpec:
    name: str
    applied_to_body: str
    force_expressed_in_body: str
    force_identifier: str


def _text(el: ET.Element, tag: str, default: str = "") -> str:
    x = el.find(tag)
    return (x.text or "").strip() if x is not None and x.text else default


def read_external_loads(xml_path: str | Path) -> tuple[Path, list[ExternalForceSpec]]:
    """Parse an ExternalLoads file -> (data file path, forces). The data file is resolved relative
    to the XML's folder, as OpenSim does."""
    p = Path(xml_path)
    if not p.is_file():
        raise PhysinvInputError(f"{p}: external loads file not found")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as e:
        raise PhysinvInputError(f"{p}: not valid XML ({e})") from None
    el = root if root.tag == "ExternalLoads" else root.find(".//ExternalLoads")
    if el is None:
        raise PhysinvInputError(f"{p}: no <ExternalLoads> element; is this an OpenSim external loads file?")
    datafile = _text(el, "datafile")
    if not datafile:
        raise PhysinvInputError(f"{p}: <datafile> is empty; name the .mot file with the force data")
    dpath = Path(datafile)
    if not dpath.is_absolute():
        dpath = p.parent / dpath
    forces = []
    for ef in el.iter("ExternalForce"):
        if _text(ef, "isDisabled", "false").lower() == "true":
            continue
        forces.append(ExternalForceSpec(
            name=ef.get("name", ""), applied_to_body=_text(ef, "applied_to_body"),
            force_expressed_in_body=_text(ef, "force_expressed_in_body", "ground"),
            force_identifier=_text(ef, "force_identifier")))
    if not forces:
        raise PhysinvInputError(f"{p}: no enabled <ExternalForce> in the external loads")
    return dpath, forces


def vertical_grf(xml_path: str | Path, table: Table | None = None) -> tuple[Table, list[str], np.ndarray]:
    """(data table, body names [F], vertical force [T_data, F]) for each ExternalForce."""
    dpath, forces = read_external_loads(xml_path)
    if table is None:
        if not dpath.is_file():
            raise PhysinvInputError(f"{xml_path}: its <datafile> {dpath} was not found")
        table = read_table(dpath)
    cols = []
    for f in forces:
        lab = f.force_identifier + "y"
        if lab not in table.columns:
            raise PhysinvInputError(f"{dpath}: no column {lab!r} for ExternalForce {f.name!r} "
                                    f"(force_identifier {f.force_identifier!r} + 'y')")
        if f.force_expressed_in_body != "ground":
            warnings.warn(f"{xml_path}: ExternalForce {f.name!r} is expressed in body "
                          f"{f.force_expressed_in_body!r}; grf_vertical takes its y component as vertical.",
                          PhysinvDataWarning, stacklevel=2)
        cols.append(table.columns.index(lab))
    return table, [f.applied_to_body for f in forces], table.data[:, cols]
