"""The preamble of a subprocess script that makes some top-level packages unimportable (a meta path finder that
refuses them), for the tests that show one package works without another."""

from __future__ import annotations

__all__ = ["import_blocker"]


def import_blocker(blocked: tuple[str, ...]) -> str:
    """Python source that, run first in a fresh interpreter, makes every import of the given top-level packages (and
    their submodules) raise ImportError; it defines BLOCKED for the checks that follow."""
    return f"""
import importlib, importlib.abc, pkgutil, sys
BLOCKED = {tuple(blocked)!r}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{{name}} blocked by the test")
        return None
sys.meta_path.insert(0, Block())
"""
