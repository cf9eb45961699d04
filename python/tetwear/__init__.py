"""tetwear: DEM simulation in which granular flow wears tetrahedral walls away.

The compiled engine is the extension ``tetwear._core``; a plain CMake build puts it in
``<build>/pkg/tetwear/``, which ``pkgutil.extend_path`` joins to this package when that folder is on
``sys.path``. Submodules load lazily so that ``import tetwear`` is cheap and the pure-Python parts
(scene validation, outputs) work without the extension.
"""
__path__ = __import__("pkgutil").extend_path(__path__, __name__)
__version__ = "0.1.0"

import importlib as _importlib

# Names served lazily: attribute -> (module, attribute or None for the module itself).
_LAZY = {
    "Scene": ("tetwear.model.scene", "Scene"),
    "Run": ("tetwear.run.runner", "Run"),
    "TetwearError": ("tetwear.errors", "TetwearError"),
    "SceneError": ("tetwear.errors", "SceneError"),
    "InputError": ("tetwear.errors", "InputError"),
}
# The layers, bottom to top (docs/architecture.md): model, run, post, experiments, cli.
_SUBMODULES = {"errors", "fsutil", "argtypes", "model", "run", "post", "experiments", "cli"}


def __getattr__(name):
    if name in _LAZY:
        mod, attr = _LAZY[name]
        value = getattr(_importlib.import_module(mod), attr)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'tetwear' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | _SUBMODULES)
