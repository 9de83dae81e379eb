"""Saving and loading a trained network: equinox serialisation of its arrays plus a JSON
of its settings, both written through :mod:`floodjax.io` (atomic, durable).

``save_network("net.eqx", network)`` writes

- ``net.eqx``: the leaves (:func:`equinox.tree_serialise_leaves`);
- ``net.eqx.json``: ``{"format": "floodjax.rbf_network", "version": 1, "settings": …,
  "sha256": …, "bytes": …, "info": …}``: the static settings (embedding, horizon, number
  of centres, width layout, sampling interval, units) needed to rebuild the network's
  structure, and the checksum and size of the leaves file.

:func:`load_network` checks the JSON (format, version), the leaves file against the
checksum, and the shapes; a damaged, truncated, mismatched or foreign file raises
:class:`floodjax.io.FileFormatError` naming the file and the problem.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import Optional, Union

import equinox as eqx
import numpy as np

from ..io import FileFormatError, atomic_write_bytes, read_json, write_json
from .network import RBFNetwork

__all__ = ["load_network", "save_network", "settings_path"]

FORMAT = "floodjax.rbf_network"
VERSION = 1


def settings_path(path: Union[str, Path]) -> Path:
    """The JSON written beside a saved network: ``<path>.json``."""
    p = Path(path)
    return p.with_name(p.name + ".json")


def save_network(path: Union[str, Path], network: RBFNetwork, *, info: Optional[dict] = None) -> Path:
    """Save `network` to `path` (leaves) and ``<path>.json`` (settings); `info`: any
    JSON-ready dict kept with the settings (e.g. ``fit.to_dict()``). Returns `path`."""
    if not isinstance(network, RBFNetwork):
        raise TypeError(f"network must be an RBFNetwork, got {type(network).__name__}")
    path = Path(path)
    buf = io.BytesIO()
    eqx.tree_serialise_leaves(buf, network)
    data = buf.getvalue()
    atomic_write_bytes(path, data)
    write_json(
        settings_path(path),
        {
            "format": FORMAT,
            "version": VERSION,
            "settings": network.settings(),
            "leaves_file": path.name,
            "bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
            "info": info or {},
        },
    )
    return path


def _skeleton(settings: dict, jpath: Path) -> RBFNetwork:
    try:
        M, n = int(settings["n_centres"]), int(settings["dim"])
        per = bool(settings["per_centre_widths"])
        return RBFNetwork(
            np.zeros((M, n)), np.zeros((M,) if per else ()), np.zeros(M), np.zeros(n), 0.0, 0.0, 1.0,
            dim=n, lag=int(settings["lag"]), horizon=int(settings["horizon"]),
            sampling_interval=settings.get("sampling_interval"), units=str(settings.get("units", "")),
        )
    except (KeyError, TypeError, ValueError) as e:
        raise FileFormatError(jpath, f"has invalid network settings ({type(e).__name__}: {e})") from None


def load_network(path: Union[str, Path]) -> RBFNetwork:
    """Load a network written by :func:`save_network`.

    **Raises** ``FileNotFoundError`` if either file is missing; :class:`FileFormatError`
    naming the file for a damaged or foreign settings file, a leaves file that does not
    match its checksum (damaged, truncated, or from another save), or leaves that do not
    fit the settings.
    """
    path = Path(path)
    jpath = settings_path(path)
    if not jpath.exists():
        raise FileNotFoundError(f"no settings file {jpath} beside {path} (save_network writes both)")
    meta = read_json(jpath, format=FORMAT)
    v = meta.get("version")
    if not isinstance(v, int) or v > VERSION:
        raise FileFormatError(jpath, f"has format version {v!r}; this floodjax reads versions up to {VERSION}")
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    data = path.read_bytes()
    if len(data) != meta.get("bytes") or hashlib.sha256(data).hexdigest() != meta.get("sha256"):
        raise FileFormatError(
            path, f"does not match its settings file {jpath.name} (size or checksum differ: the file is damaged, "
            "truncated, or from another save)"
        )
    skel = _skeleton(meta.get("settings") or {}, jpath)
    try:
        net = eqx.tree_deserialise_leaves(io.BytesIO(data), skel)
    except Exception as e:  # noqa: BLE001 - any failure to decode is a format error of this file
        raise FileFormatError(path, f"could not be read as the network described by {jpath.name} "
                              f"({type(e).__name__}: {e})") from None
    import jax

    for got, want in zip(jax.tree_util.tree_leaves(net), jax.tree_util.tree_leaves(skel)):
        if np.shape(got) != np.shape(want):
            raise FileFormatError(path, f"holds an array of shape {np.shape(got)} where the settings in {jpath.name} "
                                  f"describe {np.shape(want)}")
    return net
