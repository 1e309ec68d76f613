"""``.esostc-manifest.json``: the sha256 of every file of an output folder, by which a later run
knows the folder as esostc's own, unedited output (``manifest_owner``).
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from .. import GENERATOR
from .guard import Owner

MANIFEST = ".esostc-manifest.json"    # in a manifest folder: every file with its sha256
MANIFEST_FORMAT = 1


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_manifest(folder: Path, kind: str) -> None:
    """``.esostc-manifest.json``: every file of ``folder`` (flat) with its sha256."""
    files = {}
    for entry in sorted(folder.iterdir()):
        if entry.name == MANIFEST:
            continue
        if entry.is_symlink() or not entry.is_file():
            raise ValueError(f"{entry}: a manifest folder holds plain files only")
        files[entry.name] = sha256_file(entry)
    doc = {"esostc_manifest": MANIFEST_FORMAT, "kind": kind, "generator": GENERATOR, "files": files}
    with open(folder / MANIFEST, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(json.dumps(doc, indent=1, sort_keys=True) + "\n")


def check_manifest(folder: Path, kind: str) -> str | None:
    """None when ``folder`` is empty or holds exactly files its manifest lists, unedited."""
    entries = sorted(folder.iterdir())
    if not entries:
        return None
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        listed = doc["files"]
        ok = doc.get("esostc_manifest") == MANIFEST_FORMAT and isinstance(listed, dict)
    except (OSError, ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        ok = False
    if not ok:
        return f"{folder} is not empty and holds no {MANIFEST} of esostc {kind} output"
    if doc.get("kind") != kind:
        return f"{folder} holds esostc {doc.get('kind')} output, not {kind} output"
    for entry in entries:
        if entry.name == MANIFEST:
            continue
        want = listed.get(entry.name)
        if want is None:
            return f"{entry} is not part of esostc's {kind} output"
        if entry.is_symlink() or not entry.is_file() or sha256_file(entry) != want:
            return f"{entry} was changed since esostc wrote it"
    return None


def manifest_claims(folder: Path) -> set[str]:
    """The files the manifest of ``folder`` lists (edited or not), and the manifest itself."""
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        listed = doc["files"]
        if doc.get("esostc_manifest") != MANIFEST_FORMAT or not isinstance(listed, dict):
            return set()
    except (OSError, ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        return set()
    return {MANIFEST} | {n for n in listed if isinstance(n, str)}


def manifest_owner(kind: str) -> Owner:
    """The ownership check of a folder written with ``manifest=kind``."""
    return Owner(lambda folder: check_manifest(folder, kind), manifest_claims)

