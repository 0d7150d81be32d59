"""Helpers shared by the tests (tests/ is on sys.path through its conftest)."""

from pathlib import Path


def load_script(name: str, path: Path):
    """Import a script (tasks/*.py, tools/*.py) as a module, once per session."""
    import importlib.util
    import sys

    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
