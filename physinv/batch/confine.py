"""Confinement of the manifest's ``output`` column: every trial folder lies inside the batch's ``--out``.

Checked for the whole manifest before any trial runs (:func:`check_outputs`). An ``output`` is
refused when it

* is absolute, or has a ``..`` component (even one that stays inside: ``sub/../shared`` is an
  alias of ``shared``);
* resolves (symlinks followed) outside ``--out``, or to ``--out`` itself;
* starts with a name the batch uses itself (``trials``, ``summary.csv``, ``summary.json``,
  ``report.md``, hidden names);
* resolves to the same folder as another trial's output (ignoring case, as on macOS/Windows file
  systems), or inside / around it (publishing one would replace the other).
"""
from __future__ import annotations

import os
from pathlib import Path, PurePath
from typing import Sequence

from physinv.errors import PhysinvInputError

RESERVED = ("trials", "summary.csv", "summary.json", "report.md")


def trial_output(out: Path, output: PurePath, where: str) -> Path:
    """The resolved folder of a manifest ``output`` inside ``out``; PhysinvInputError when it escapes."""
    text = str(output)
    if output.is_absolute() or text.startswith("~"):
        raise PhysinvInputError(f"{where}, column 'output': {text!r} is absolute; give a folder relative to the batch's "
                                "--out (trial folders stay inside it)")
    parts = output.parts
    if ".." in parts:
        raise PhysinvInputError(f"{where}, column 'output': {text!r} contains '..'; give a plain folder relative to "
                                "--out (no '..', which could alias another trial's folder or leave --out)")
    if not parts or parts == (".",):
        raise PhysinvInputError(f"{where}, column 'output': {text!r} is --out itself; give a sub-folder")
    first = parts[0]
    if first.lower() in RESERVED or first.startswith("."):
        raise PhysinvInputError(f"{where}, column 'output': {text!r} starts with {first!r}, a name the batch uses "
                                f"itself ({', '.join(RESERVED)}, hidden names); choose another folder name")
    root = Path(os.path.realpath(out))
    folder = Path(os.path.realpath(root / output))
    if folder == root or root not in folder.parents:
        raise PhysinvInputError(f"{where}, column 'output': {text!r} resolves to {folder}, outside --out {root} "
                                "(through a symbolic link?); trial folders must stay inside --out")
    return folder


def check_outputs(specs: Sequence, out: Path) -> dict[str, Path]:
    """``{trial id: resolved folder}`` of the trials with an ``output``; PhysinvInputError for any escape,
    alias or nesting (see the module docstring)."""
    folders: dict[str, Path] = {}
    owner: dict[str, tuple[str, Path]] = {}
    for s in specs:
        if s.output is None:
            continue
        folder = trial_output(Path(out), s.output, s.where)
        key = str(folder).lower()
        if key in owner:
            raise PhysinvInputError(f"{s.where}, column 'output': {str(s.output)!r} is the same folder ({folder}) as the "
                                    f"output of {owner[key][0]}; two trials never share a folder")
        owner[key] = (s.where, folder)
        folders[s.id] = folder
    for key, (where, folder) in owner.items():
        outer = next((str(p).lower() for p in folder.parents if str(p).lower() in owner), None)
        if outer is not None:
            raise PhysinvInputError(f"{where}, column 'output': {folder} lies inside the output folder of "
                                    f"{owner[outer][0]}; trial folders must not nest (publishing one replaces the other)")
    return folders
