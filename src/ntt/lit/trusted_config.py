"""Which classes a config saved in a checkpoint may make Hydra instantiate.

A checkpoint is data from wherever it came from, but the run config saved in it names classes by
``_target_`` that :func:`hydra.utils.instantiate` imports and calls with the config's arguments:
``{"_target_": "numpy.savetxt", "fname": ...}`` would write a file of the checkpoint author's
choosing. :func:`check_saved_config` therefore walks the whole saved config (every mapping and
list, at any depth: ``_args_``, nested parts, lists) *before* anything is instantiated and accepts
a ``_target_`` only when it resolves, the way Hydra resolves it, to a class defined in the ``ntt``
package; in the sections of the training run that evaluation never instantiates (``trainer``,
``logger``, ``callbacks``) a class of ``lightning.pytorch`` too. The path must also start with
one of those package names, and the resolved object must be a class whose ``__module__`` is in
the package (``ntt.lit.checkpoint.torch.save`` resolves to ``torch.save``: refused). Interpolations
(``${...}``) are refused anywhere: a saved config is stored resolved, and an interpolation could
compute a target after the check.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from hydra.utils import get_object

from ntt.lit.checkpoint import CheckpointError

TARGET = "_target_"
OWN = ("ntt",)
TRAINING_ONLY = {section: ("ntt", "lightning") for section in ("trainer", "logger", "callbacks")}


class UntrustedConfigError(CheckpointError):
    """A saved config names a class outside the trusted packages, or holds an interpolation."""


def walk(node: Any, where: str = "") -> Iterator[tuple[str, Any, Any]]:
    """``(key path, key, value)`` of every entry of a plain config tree (mappings and lists, depth
    first); list items have the key None and the path ``<list>[i]``."""
    if isinstance(node, Mapping):
        for key, value in node.items():
            path = f"{where}.{key}" if where else str(key)
            yield path, key, value
            yield from walk(value, path)
    elif isinstance(node, list | tuple):
        for i, value in enumerate(node):
            path = f"{where}[{i}]"
            yield path, None, value
            yield from walk(value, path)


def untrusted(target: Any, packages: tuple[str, ...]) -> str | None:
    """Why ``target`` may not be instantiated (None when it is a class defined in ``packages``)."""
    if not isinstance(target, str):
        return f"is a {type(target).__name__}, not a class path"
    if target.split(".", 1)[0] not in packages:
        return f"is outside the trusted packages {list(packages)}"
    try:
        obj = get_object(target)
    except Exception as err:  # noqa: BLE001  (any import error means: cannot be checked)
        return f"does not resolve ({type(err).__name__})"
    module = getattr(obj, "__module__", None) or ""
    if not isinstance(obj, type) or module.split(".", 1)[0] not in packages:
        return f"resolves to {obj!r} of module {module!r}, not to a class of {list(packages)}"
    return None


def check_saved_config(config: Mapping[str, Any], source: str) -> None:
    """UntrustedConfigError naming ``source`` (the checkpoint), the key and the target of the first
    ``_target_`` that is not a trusted class, or of the first interpolation, anywhere in ``config``
    (the plain saved config: nested mappings and lists)."""
    for path, key, value in walk(config):
        if isinstance(value, str) and "${" in value:
            raise UntrustedConfigError(
                f"{source}: saved config key {path} holds an interpolation {value!r}; a saved config is "
                "stored resolved, so this checkpoint was not written by ntt-train (refused)"
            )
        if key != TARGET:
            continue
        packages = TRAINING_ONLY.get(path.split(".", 1)[0].split("[", 1)[0], OWN)
        reason = untrusted(value, packages)
        if reason is not None:
            raise UntrustedConfigError(
                f"{source}: saved config key {path} = {value!r} {reason}; only classes of the ntt package "
                "may be instantiated from a checkpoint's config (refused, nothing was instantiated)"
            )
